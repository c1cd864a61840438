#include "ethead/tracking/layouts.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <map>
#include <set>

#include "ethead/audio/decode.h"
#include "ethead/audio/media.h"
#include "ethead/audio/write.h"
#include "ethead/core/error.h"
#include "ethead/core/progress.h"
#include "ethead/core/rates.h"
#include "ethead/data/protocols.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::tracking {
namespace fs = std::filesystem;

DatasetLayout ParseDatasetLayout(const std::string& name) {
  if (name == "ravdess") return DatasetLayout::kRavdess;
  if (name == "mead") return DatasetLayout::kMead;
  if (name == "hdtf") return DatasetLayout::kHdtf;
  if (name == "flat") return DatasetLayout::kFlat;
  ETHEAD_FAIL("unknown layout '", name, "' (expected ravdess, mead, hdtf or flat)");
}

const char* DatasetLayoutName(DatasetLayout layout) {
  switch (layout) {
    case DatasetLayout::kRavdess:
      return "ravdess";
    case DatasetLayout::kMead:
      return "mead";
    case DatasetLayout::kHdtf:
      return "hdtf";
    case DatasetLayout::kFlat:
      return "flat";
  }
  return "?";
}

namespace {

bool AllDigits(const std::string& s) {
  return !s.empty() &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

// `base` (a path without extension) with each media extension.
void AddWithExtensions(const fs::path& base, std::vector<std::string>* out) {
  for (const auto& ext : audio::SpeechFileExtensions()) out->push_back(base.string() + ext);
}

bool IsMediaFile(const fs::path& p) {
  const auto& exts = audio::SpeechFileExtensions();
  return std::find(exts.begin(), exts.end(), p.extension().string()) != exts.end();
}

const std::set<std::string>& MeadEmotionWords() {
  static const std::set<std::string> kWords = {"angry", "contempt", "disgusted", "fear",
                                               "happy", "neutral",  "sad",       "surprised"};
  return kWords;
}

}  // namespace

LayoutScan ScanLayout(DatasetLayout layout, const std::string& input, const std::string& media,
                      const ImportConfig& config) {
  ETHEAD_CHECK(fs::is_directory(input), "tracker folder '", input, "' does not exist");
  ETHEAD_CHECK(media.empty() || fs::is_directory(media), "media folder (--video) '", media,
               "' does not exist");
  std::vector<fs::path> files;
  for (const auto& e :
       fs::recursive_directory_iterator(input, fs::directory_options::follow_directory_symlink)) {
    if (e.is_regular_file() && e.path().extension() == ".npz") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  // RAVDESS: media files by stem, for the other releases of a recording.
  std::map<std::string, std::vector<std::string>> media_by_stem;
  if (layout == DatasetLayout::kRavdess && !media.empty()) {
    for (const auto& e :
         fs::recursive_directory_iterator(media, fs::directory_options::follow_directory_symlink)) {
      if (e.is_regular_file() && IsMediaFile(e.path()))
        media_by_stem[e.path().stem().string()].push_back(e.path().string());
    }
    for (auto& [stem, paths] : media_by_stem) std::sort(paths.begin(), paths.end());
  }

  LayoutScan scan;
  std::map<std::string, std::string> seen;  // name -> tracker file
  for (const fs::path& file : files) {
    const fs::path rel = file.lexically_relative(input);
    const std::string stem = file.stem().string();
    ImportItem item;
    item.tracker = file.string();
    fs::path sidecar = file;
    sidecar.replace_extension();
    for (const auto& ext : audio::SpeechFileExtensions()) {
      if (ext == ".npz") continue;
      item.audio_from.push_back(sidecar.string() + ext);
    }
    fs::path rel_base = rel;
    rel_base.replace_extension();
    try {
      switch (layout) {
        case DatasetLayout::kRavdess: {
          const data::RavdessName r = data::ParseRavdessName(stem);
          const std::string folder = rel.parent_path().filename().string();
          const std::string actor = StrCat("Actor_", r.actor < 10 ? "0" : "", r.actor);
          ETHEAD_CHECK(folder == actor, "expected it in the folder ", actor,
                       " (RAVDESS layout: Actor_XX/MM-VV-EE-II-SS-RR-AA), found in '",
                       rel.parent_path().generic_string(), "'");
          ETHEAD_CHECK(r.vocal_channel == 1,
                       "a RAVDESS song (vocal channel 02); the paper uses the speech clips");
          item.name = stem;
          if (!media.empty()) {
            AddWithExtensions(fs::path(media) / rel_base, &item.audio_from);
            // The same recording in the audio-video (01) or audio-only (03) release.
            for (const char* modality : {"01", "03"}) {
              const std::string other = modality + stem.substr(2);
              auto it = media_by_stem.find(other);
              if (it != media_by_stem.end())
                item.audio_from.insert(item.audio_from.end(), it->second.begin(), it->second.end());
            }
          }
          break;
        }
        case DatasetLayout::kMead: {
          std::vector<std::string> parts;
          for (const auto& p : rel_base) parts.push_back(p.string());
          const std::string expect =
              "expected <subject>/video/<view>/<emotion>/level_<k>/<nnn>.npz (MEAD layout, e.g. "
              "M003/video/front/angry/level_1/001.npz)";
          ETHEAD_CHECK(parts.size() == 6, expect);
          const std::string &subject = parts[0], &view = parts[2], &emotion = parts[3],
                            &level = parts[4], &number = parts[5];
          ETHEAD_CHECK(subject.size() == 4 && (subject[0] == 'M' || subject[0] == 'W') &&
                           AllDigits(subject.substr(1)),
                       expect, "; subject '", subject, "' is not M or W and three digits");
          ETHEAD_CHECK(parts[1] == "video", expect, "; the second folder is '", parts[1], "'");
          ETHEAD_CHECK(MeadEmotionWords().count(emotion), expect, "; '", emotion,
                       "' is not a MEAD emotion (angry, contempt, disgusted, fear, happy, "
                       "neutral, sad, surprised)");
          ETHEAD_CHECK(level.compare(0, 6, "level_") == 0 && AllDigits(level.substr(6)), expect,
                       "; '", level, "' is not level_<k>");
          ETHEAD_CHECK(AllDigits(number), expect, "; '", number, "' is not a clip number");
          if (view != config.mead_view) {
            scan.skipped.push_back({file.string(), "MEAD view '" + view + "', not mead_view '" +
                                                       config.mead_view + "'"});
            continue;
          }
          item.name = subject + "_" + view + "_" + emotion + "_" + level + "_" + number;
          data::ParseMeadName(item.name);
          if (!media.empty()) {
            const fs::path audio_base =
                fs::path(media) / subject / "audio" / emotion / level / number;
            AddWithExtensions(audio_base, &item.audio_from);
            AddWithExtensions(fs::path(media) / rel_base, &item.audio_from);
          }
          break;
        }
        case DatasetLayout::kHdtf: {
          ETHEAD_CHECK(data::IsHdtfName(stem),
                       "not an HDTF clip name (RD_, WDA_ or WRA_, a name, '_', digits, e.g. "
                       "WDA_BarackObama_000)");
          item.name = stem;
          if (!media.empty()) {
            AddWithExtensions(fs::path(media) / rel_base, &item.audio_from);
            AddWithExtensions(fs::path(media) / stem, &item.audio_from);
          }
          break;
        }
        case DatasetLayout::kFlat: {
          item.name = rel_base.generic_string();
          std::replace(item.name.begin(), item.name.end(), '/', '_');
          if (!media.empty()) AddWithExtensions(fs::path(media) / rel_base, &item.audio_from);
          break;
        }
      }
    } catch (const Error& e) {
      scan.skipped.push_back({file.string(), e.what()});
      continue;
    }
    auto [it, inserted] = seen.emplace(item.name, item.tracker);
    ETHEAD_CHECK(inserted, "'", item.tracker, "' and '", it->second, "' both become clip '",
                 item.name, "'");
    scan.items.push_back(std::move(item));
  }
  std::sort(scan.items.begin(), scan.items.end(),
            [](const ImportItem& a, const ImportItem& b) { return a.name < b.name; });
  return scan;
}

namespace {

constexpr const char* kImportMarker = "import.json";

// An existing output folder may be replaced only when it is empty or holds
// exactly what an earlier import wrote.
void CheckReplaceable(const std::string& output) {
  if (!fs::exists(output)) return;
  ETHEAD_CHECK(fs::is_directory(output), "--output '", output, "' exists and is not a folder");
  if (fs::is_empty(output)) return;
  const fs::path marker = fs::path(output) / kImportMarker;
  ETHEAD_CHECK(fs::exists(marker), "--output '", output,
               "' exists and was not made by `ethead import` (no import.json): choose another "
               "folder");
  // io::AtomicDirectory marks every folder it commits (io/output_policy.h).
  std::set<std::string> ours = {kImportMarker, io::kOutputMarker};
  const Json j = LoadJsonFile(marker.string());
  ETHEAD_CHECK(j.contains("clips") && j["clips"].is_array(), "'", marker.string(),
               "' is not an import report (no clips list)");
  for (const auto& c : j["clips"]) {
    const std::string name = c.value("name", "");
    ours.insert(name + ".npz");
    ours.insert(name + ".wav");
  }
  for (const auto& e : fs::directory_iterator(output)) {
    const std::string n = e.path().filename().string();
    ETHEAD_CHECK(ours.count(n), "--output '", output, "' holds '", n,
                 "', which the earlier import did not write: not replacing it");
  }
}

}  // namespace

DatasetImportSummary ImportDataset(const DatasetImportOptions& options) {
  options.config.Validate();
  ETHEAD_CHECK(!options.output.empty(), "no output folder");
  {
    const fs::path in = fs::weakly_canonical(options.input);
    const fs::path out = fs::weakly_canonical(options.output);
    const auto mismatch = std::mismatch(in.begin(), in.end(), out.begin(), out.end());
    ETHEAD_CHECK(mismatch.first != in.end(), "--output '", options.output,
                 "' lies inside --input '", options.input, "'");
  }
  CheckReplaceable(options.output);
  const LayoutScan scan = ScanLayout(options.layout, options.input, options.media, options.config);
  DatasetImportSummary summary;
  summary.skipped = scan.skipped;
  if (options.strict && !scan.skipped.empty()) {
    ETHEAD_FAIL("'", scan.skipped.front().first, "': ", scan.skipped.front().second);
  }
  io::AtomicDirectory dir(options.output);
  Json clips = Json::array(), sources = Json::array();
  Progress progress("import " + options.input, static_cast<int64_t>(scan.items.size()), "files");
  for (const ImportItem& item : scan.items) {
    try {
      WithContext("importing '" + item.tracker + "'", [&] {
        const TrackedFrames frames =
            ReadTrackerFile(item.tracker, options.format, options.video_fps);
        std::string audio_path;
        for (const auto& c : item.audio_from) {
          if (fs::is_regular_file(c)) {
            audio_path = c;
            break;
          }
        }
        ETHEAD_CHECK(!audio_path.empty(), "no audio found (an audio file beside it",
                     options.media.empty() ? ", and no --video tree given"
                                           : ", or the video / audio in the --video tree",
                     "; first looked for '", item.audio_from.front(), "')");
        const std::vector<float> signal = audio::LoadSpeechFile(audio_path);
        ConversionReport report;
        const std::vector<ConvertedClip> parts =
            WithContext("with audio '" + audio_path + "'",
                        [&] { return ConvertTracking(frames, signal, options.config, &report); });
        ETHEAD_CHECK(!report.dropped, "dropped: a run of ", "lost frames longer than ",
                     options.config.max_gap_seconds, " s (long_gap = \"drop\")");
        ETHEAD_CHECK(!parts.empty(), "no part of at least ", options.config.min_segment_seconds,
                     " s between long runs of lost frames");
        Json src = {{"tracker", item.tracker},
                    {"audio", audio_path},
                    {"frames", report.frames},
                    {"fps", frames.fps},
                    {"lost", report.lost},
                    {"jumps", report.jumps},
                    {"filled", report.filled},
                    {"long_gaps", report.long_gaps},
                    {"short_parts_dropped", report.short_parts},
                    {"clips", Json::array()}};
        for (const ConvertedClip& c : parts) {
          const std::string name = item.name + c.suffix;
          audio::WriteWav16(dir.Path(name + ".wav"), c.audio, kSpeechRate);
          flame::WriteFlameSequence(dir.Path(name + ".npz"), c.seq);
          clips.push_back({{"name", name},
                           {"source", item.tracker},
                           {"start_seconds", c.start_seconds},
                           {"frames", c.seq.frames()}});
          src["clips"].push_back(name);
          ++summary.clips;
          summary.seconds += static_cast<double>(c.audio.size()) / kSpeechRate;
        }
        sources.push_back(src);
        ++summary.sources;
      });
    } catch (const Error& e) {
      if (options.strict) throw;
      summary.skipped.push_back({item.tracker, e.what()});
      spdlog::warn("skipped: {}", e.what());
    }
    progress.Advance();
  }
  progress.Finish();
  if (summary.clips == 0) {
    std::string why;
    for (size_t i = 0; i < summary.skipped.size() && i < 3; ++i)
      why += "\n  " + summary.skipped[i].first + ": " + summary.skipped[i].second;
    ETHEAD_FAIL("no clip imported from '", options.input, "' (", scan.items.size(),
                " tracker file(s) in the ", DatasetLayoutName(options.layout), " layout, ",
                summary.skipped.size(), " skipped)", why);
  }
  Json skipped = Json::array();
  for (const auto& [file, why] : summary.skipped) skipped.push_back({{"file", file}, {"why", why}});
  const Json report = {{"made_by", "ethead import"},
                       {"format", TrackerFormatName(options.format)},
                       {"layout", DatasetLayoutName(options.layout)},
                       {"input", options.input},
                       {"media", options.media},
                       {"video_fps", options.video_fps},
                       {"config", ToJson(options.config)},
                       {"clips", clips},
                       {"sources", sources},
                       {"skipped", skipped}};
  io::WriteFileAtomic(dir.Path(kImportMarker), report.dump(2) + "\n");
  dir.Commit();
  return summary;
}

}  // namespace ethead::tracking
