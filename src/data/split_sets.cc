#include "ethead/data/split_sets.h"

#include <filesystem>
#include <set>

#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::data {
namespace fs = std::filesystem;

SplitProtocol ParseSplitProtocol(const std::string& name) {
  if (name == "ravdess") return SplitProtocol::kRavdess;
  if (name == "ood") return SplitProtocol::kOutOfDomain;
  ETHEAD_FAIL("unknown protocol '", name, "' (expected ravdess or ood)");
}

namespace {

template <typename Fn>
bool Parses(Fn&& fn) {
  try {
    fn();
    return true;
  } catch (const Error&) {
    return false;
  }
}

std::string StemOf(const std::string& name) { return fs::path(name).filename().string(); }

std::string ActorOf(const std::string& name, const std::string& dataset) {
  if (dataset == "ravdess") {
    const int a = ParseRavdessName(name).actor;
    return StrCat("Actor_", a < 10 ? "0" : "", a);
  }
  if (dataset == "mead") return ParseMeadName(name).subject;
  return "HDTF";
}

constexpr const char* kSplitMarker = "split.json";
const char* const kSets[] = {"train", "val", "test"};

void CheckReplaceable(const std::string& output) {
  if (!fs::exists(output)) return;
  ETHEAD_CHECK(fs::is_directory(output), "--output '", output, "' exists and is not a folder");
  if (fs::is_empty(output)) return;
  ETHEAD_CHECK(fs::exists(fs::path(output) / kSplitMarker), "--output '", output,
               "' exists and was not made by `ethead split` (no split.json): choose another "
               "folder");
  // io::AtomicDirectory marks every folder it commits (io/output_policy.h).
  std::set<std::string> ours = {kSplitMarker, io::kOutputMarker};
  for (const char* s : kSets) {
    ours.insert(s);
    ours.insert(std::string(s) + ".txt");
  }
  for (const auto& e : fs::directory_iterator(output)) {
    const std::string n = e.path().filename().string();
    ETHEAD_CHECK(ours.count(n), "--output '", output, "' holds '", n,
                 "', which `ethead split` did not write: not replacing it");
  }
  for (const char* s : kSets) {
    const fs::path d = fs::path(output) / s;
    if (!fs::exists(fs::symlink_status(d))) continue;
    ETHEAD_CHECK(fs::is_directory(fs::symlink_status(d)), "--output '", output, "': '", s,
                 "' is not a folder: not replacing it");
    for (const auto& e : fs::recursive_directory_iterator(d)) {
      const fs::file_status st = e.symlink_status();
      ETHEAD_CHECK(fs::is_symlink(st) || fs::is_directory(st), "--output '", output, "': '",
                   e.path().string(), "' is not a link `ethead split` made: not replacing it");
    }
  }
}

}  // namespace

std::string DatasetOfClip(const std::string& name) {
  if (Parses([&] { ParseRavdessName(name); })) return "ravdess";
  if (Parses([&] { ParseMeadName(name); })) return "mead";
  if (IsHdtfName(StemOf(name))) return "hdtf";
  ETHEAD_FAIL(
      "clip '", name,
      "' is neither a RAVDESS (MM-VV-EE-II-SS-RR-AA), a MEAD "
      "(<subject>_<view>_<emotion>_level_<k>_<nnn>) nor an HDTF (RD_/WDA_/WRA_<name>_<nnn>) "
      "name");
}

SplitSummary WriteSplit(SplitProtocol protocol, const std::vector<std::string>& data,
                        const std::string& output, const OutOfDomainConfig& config) {
  config.Validate();
  ETHEAD_CHECK(!data.empty(), "no --data folder");
  std::map<std::string, ClipFiles> by_name;
  std::vector<std::string> ravdess, hdtf, mead;
  for (const std::string& root : data) {
    for (ClipFiles& c : ListClips(root)) {
      ETHEAD_CHECK(!by_name.count(c.name), "clip '", c.name, "' is in two --data folders ('",
                   by_name.at(c.name).motion, "' and '", c.motion, "')");
      const std::string dataset =
          protocol == SplitProtocol::kRavdess ? "ravdess" : DatasetOfClip(c.name);
      (dataset == "ravdess" ? ravdess : dataset == "mead" ? mead : hdtf).push_back(c.name);
      by_name.emplace(c.name, std::move(c));
    }
  }
  const Split split = protocol == SplitProtocol::kRavdess
                          ? SplitRavdess(ravdess, config.ravdess)
                          : SplitOutOfDomain(ravdess, hdtf, mead, config);
  CheckReplaceable(output);

  io::AtomicDirectory dir(output);
  SplitSummary summary;
  Json counts = Json::object();
  const std::vector<std::string>* lists[] = {&split.train, &split.validation, &split.test};
  for (int s = 0; s < 3; ++s) {
    const std::string set = kSets[s];
    const fs::path folder = dir.Path(set);
    fs::create_directories(folder);
    SetCounts& sc = summary.sets[set];
    std::string list;
    for (const std::string& name : *lists[s]) {
      const ClipFiles& c = by_name.at(name);
      const fs::path motion = fs::absolute(c.motion).lexically_normal();
      const fs::path audio = fs::absolute(c.audio).lexically_normal();
      const fs::path link = folder / (name + ".npz");
      fs::create_directories(link.parent_path());
      fs::create_symlink(motion, link);
      fs::create_symlink(audio, folder / (name + audio.extension().string()));
      list += motion.string() + "\n";
      ++sc.clips;
      const std::string dataset =
          protocol == SplitProtocol::kRavdess ? "ravdess" : DatasetOfClip(name);
      ++sc.by_actor[ActorOf(name, dataset)];
      const std::string emotion = EmotionOfClip(name);
      ++sc.by_emotion[emotion.empty() ? "-" : emotion];
    }
    io::WriteFileAtomic(dir.Path(set + ".txt"), list);
    counts[set] = {{"clips", sc.clips}, {"by_actor", sc.by_actor}, {"by_emotion", sc.by_emotion}};
  }
  const Json marker = {{"made_by", "ethead split"},
                       {"protocol", protocol == SplitProtocol::kRavdess ? "ravdess" : "ood"},
                       {"data", data},
                       {"config", ToJson(config)},
                       {"counts", counts}};
  io::WriteFileAtomic(dir.Path(kSplitMarker), marker.dump(2) + "\n");
  dir.Commit();
  return summary;
}

}  // namespace ethead::data
