#include "ethead/data/protocols.h"

#include <algorithm>
#include <cctype>
#include <set>

#include "ethead/core/error.h"

namespace ethead::data {
namespace {

// The file name without folders and without everything from the first '.'.
std::string Stem(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  std::string base = slash == std::string::npos ? path : path.substr(slash + 1);
  const size_t dot = base.find('.');
  return dot == std::string::npos ? base : base.substr(0, dot);
}

std::vector<std::string> SplitOn(const std::string& s, const std::string& seps) {
  std::vector<std::string> out(1);
  for (char c : s) {
    if (seps.find(c) != std::string::npos) {
      out.emplace_back();
    } else {
      out.back() += c;
    }
  }
  return out;
}

bool AllDigits(const std::string& s) {
  return !s.empty() &&
         std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

std::string RavdessEmotionName(int code) {
  static const char* kNames[] = {"neutral", "calm",    "happy",   "sad",
                                 "angry",   "fearful", "disgust", "surprised"};
  ETHEAD_CHECK(code >= 1 && code <= 8, "RAVDESS emotion code ", code, " outside 01..08");
  return kNames[code - 1];
}

std::string RavdessName::EmotionName() const { return RavdessEmotionName(emotion); }

RavdessName ParseRavdessName(const std::string& name_or_path) {
  RavdessName r;
  r.stem = Stem(name_or_path);
  const std::string expect =
      "expected a RAVDESS name MM-VV-EE-II-SS-RR-AA (seven two-digit fields, e.g. "
      "03-01-05-02-01-01-12)";
  // A recording cut at a tracking gap (tracking/tracker_import.h) keeps its
  // fields: "<name>_part<k>".
  std::string base = r.stem;
  const size_t part = base.rfind("_part");
  if (part != std::string::npos && AllDigits(base.substr(part + 5))) base.resize(part);
  const auto fields = SplitOn(base, "-");
  ETHEAD_CHECK(fields.size() == 7, "'", name_or_path, "': ", expect, ", got ", fields.size(),
               " field(s)");
  struct Field {
    const char* name;
    int lo, hi;
    int* out;
  };
  const Field spec[7] = {
      {"modality", 1, 3, &r.modality},   {"vocal channel", 1, 2, &r.vocal_channel},
      {"emotion", 1, 8, &r.emotion},     {"intensity", 1, 2, &r.intensity},
      {"statement", 1, 2, &r.statement}, {"repetition", 1, 2, &r.repetition},
      {"actor", 1, 24, &r.actor}};
  for (int i = 0; i < 7; ++i) {
    const std::string& f = fields[i];
    ETHEAD_CHECK(f.size() == 2 && AllDigits(f), "'", name_or_path, "': ", expect, "; field ", i + 1,
                 " (", spec[i].name, ") is '", f, "'");
    const int v = std::stoi(f);
    ETHEAD_CHECK(v >= spec[i].lo && v <= spec[i].hi, "'", name_or_path, "': field ", i + 1, " (",
                 spec[i].name, ") is ", f, ", expected 0", spec[i].lo, "..",
                 spec[i].hi < 10 ? "0" : "", spec[i].hi);
    *spec[i].out = v;
  }
  ETHEAD_CHECK(!(r.emotion == 1 && r.intensity == 2), "'", name_or_path,
               "': RAVDESS has no strong-intensity (02) neutral (01) clips");
  return r;
}

MeadName ParseMeadName(const std::string& name_or_path) {
  MeadName m;
  m.stem = Stem(name_or_path);
  // Folders carry the fields in the original layout: drop only the extension.
  std::string path = name_or_path;
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find('.', slash == std::string::npos ? 0 : slash);
  if (dot != std::string::npos) path = path.substr(0, dot);
  const auto tokens = SplitOn(path, "/_-");
  static const std::pair<const char*, const char*> kEmotions[] = {
      {"angry", "angry"},  {"contempt", "contempt"},  {"disgusted", "disgust"},
      {"fear", "fearful"}, {"happy", "happy"},        {"neutral", "neutral"},
      {"sad", "sad"},      {"surprised", "surprised"}};
  for (size_t i = 0; i < tokens.size(); ++i) {
    const std::string t = Lower(tokens[i]);
    if (t.size() == 4 && (t[0] == 'm' || t[0] == 'w') && AllDigits(t.substr(1))) {
      m.subject = tokens[i];
      m.subject[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(m.subject[0])));
    }
    for (const auto& [word, label] : kEmotions) {
      if (t == word) {
        ETHEAD_CHECK(m.emotion.empty() || m.emotion == label, "'", name_or_path,
                     "': two MEAD emotions in one name ('", m.emotion, "' and '", label, "')");
        m.emotion = label;
      }
    }
    if (t == "level" && i + 1 < tokens.size() && AllDigits(tokens[i + 1])) {
      m.level = std::stoi(tokens[i + 1]);
    } else if (t.size() > 5 && t.compare(0, 5, "level") == 0 && AllDigits(t.substr(5))) {
      m.level = std::stoi(t.substr(5));
    }
  }
  ETHEAD_CHECK(!m.subject.empty(), "'", name_or_path,
               "': not a MEAD name: no subject token (M or W followed by three digits, e.g. "
               "M003_front_angry_level_1_001)");
  ETHEAD_CHECK(!m.emotion.empty(), "'", name_or_path,
               "': not a MEAD name: no emotion (angry, contempt, disgusted, fear, happy, "
               "neutral, sad, surprised)");
  return m;
}

std::string EmotionOfClip(const std::string& name_or_path) {
  try {
    return ParseRavdessName(name_or_path).EmotionName();
  } catch (const Error&) {
  }
  try {
    return ParseMeadName(name_or_path).emotion;
  } catch (const Error&) {
  }
  return "";
}

void RavdessSplitConfig::Validate() const {
  auto check_actor = [](int64_t a, const char* field) {
    ETHEAD_CHECK(a >= 1 && a <= 24, field, ": RAVDESS actors are 1..24, got ", a);
  };
  check_actor(validation_actor, "validation_actor");
  ETHEAD_CHECK(!test_actors.empty(), "test_actors: at least one actor is needed");
  std::set<int64_t> seen;
  for (int64_t a : test_actors) {
    check_actor(a, "test_actors");
    ETHEAD_CHECK(a != validation_actor, "test_actors: actor ", a, " is also validation_actor");
    ETHEAD_CHECK(seen.insert(a).second, "test_actors: actor ", a, " is listed twice");
  }
  ETHEAD_CHECK(seen_statement == 1 || seen_statement == 2, "seen_statement: expected 1 or 2, got ",
               seen_statement);
}

void OutOfDomainConfig::Validate() const {
  ravdess.Validate();
  ETHEAD_CHECK(hdtf_validation_every >= 1, "hdtf_validation_every: expected >= 1, got ",
               hdtf_validation_every);
}

namespace {

void CheckUnique(const std::vector<std::string>& names, const std::string& what) {
  std::set<std::string> stems;
  for (const auto& n : names) {
    ETHEAD_CHECK(stems.insert(Stem(n)).second, what, ": clip '", Stem(n), "' appears twice");
  }
}

// Splits RAVDESS names; in-domain test clips go to `test_out`.
void RavdessParts(const std::vector<std::string>& names, const RavdessSplitConfig& config,
                  Split* split, std::vector<std::string>* test_out) {
  config.Validate();
  CheckUnique(names, "RAVDESS");
  for (const auto& n : names) {
    const RavdessName r = ParseRavdessName(n);
    const bool test_actor = std::find(config.test_actors.begin(), config.test_actors.end(),
                                      r.actor) != config.test_actors.end();
    const bool held_out = test_actor || r.actor == config.validation_actor;
    if (!held_out || r.statement == config.seen_statement) {
      split->train.push_back(n);
    } else if (r.actor == config.validation_actor) {
      split->validation.push_back(n);
    } else {
      test_out->push_back(n);
    }
  }
}

}  // namespace

Split SplitRavdess(const std::vector<std::string>& names, const RavdessSplitConfig& config) {
  Split s;
  RavdessParts(names, config, &s, &s.test);
  return s;
}

Split SplitOutOfDomain(const std::vector<std::string>& ravdess,
                       const std::vector<std::string>& hdtf, const std::vector<std::string>& mead,
                       const OutOfDomainConfig& config) {
  config.Validate();
  Split s;
  // Every RAVDESS clip outside the in-domain validation set trains: the test
  // set is MEAD, so the in-domain test clips are not needed for testing.
  std::vector<std::string> ravdess_test;
  RavdessParts(ravdess, config.ravdess, &s, &ravdess_test);
  s.train.insert(s.train.end(), ravdess_test.begin(), ravdess_test.end());
  CheckUnique(hdtf, "HDTF");
  std::vector<std::string> sorted = hdtf;
  std::sort(sorted.begin(), sorted.end(),
            [](const std::string& a, const std::string& b) { return Stem(a) < Stem(b); });
  std::set<std::string> hdtf_val;
  for (size_t i = 0; i < sorted.size(); ++i) {
    if (i % static_cast<size_t>(config.hdtf_validation_every) ==
        static_cast<size_t>(config.hdtf_validation_every) - 1) {
      hdtf_val.insert(sorted[i]);
    }
  }
  for (const auto& n : hdtf) (hdtf_val.count(n) ? s.validation : s.train).push_back(n);
  CheckUnique(mead, "MEAD");
  for (const auto& n : mead) {
    ParseMeadName(n);
    s.test.push_back(n);
  }
  return s;
}

bool IsHdtfName(const std::string& stem) {
  for (const std::string p : {"RD_", "WDA_", "WRA_"}) {
    if (stem.compare(0, p.size(), p) != 0) continue;
    const size_t last = stem.find_last_of('_');
    return last > p.size() && last + 1 < stem.size() &&
           std::all_of(stem.begin() + static_cast<std::ptrdiff_t>(last) + 1, stem.end(),
                       [](char c) { return c >= '0' && c <= '9'; });
  }
  return false;
}

}  // namespace ethead::data
