// The paper's evaluation protocols as pure functions of clip names:
//
// In-domain (3D-RAVDESS, "seen subject, unseen utterance"): RAVDESS has 24
// actors speaking two fixed statements in eight emotions. Training gets every
// clip of 21 actors plus statement 01 of the remaining three; validation gets
// statement 02 of one of the three; test gets statement 02 of the other two.
// The paper does not say which three actors are held out; the default here is
// validation actor 22 and test actors 23 and 24 (one male, one female:
// RAVDESS's odd actors are male, even ones female), configurable.
//
// Out-of-domain ("unseen subject, unseen utterance"): train and validate on
// 3D-RAVDESS + 3D-HDTF, test on 3D-MEAD. The paper gives no validation rule;
// here RAVDESS contributes its in-domain validation clips and every other
// RAVDESS clip to training, HDTF every n-th clip (sorted by name) to
// validation and the rest to training, and MEAD is the test set.
//
// RAVDESS names are "MM-VV-EE-II-SS-RR-AA" (modality, vocal channel, emotion,
// intensity, statement, repetition, actor), e.g. 03-01-05-02-01-01-12; paths
// and extensions are ignored, and so is a "_part<k>" suffix (the parts of a
// recording that `ethead import` cut at a long tracking gap). Names that do
// not parse are errors naming the name and the field.
#ifndef ETHEAD_DATA_PROTOCOLS_H_
#define ETHEAD_DATA_PROTOCOLS_H_

#include <cstdint>
#include <string>
#include <vector>

namespace ethead::data {

struct RavdessName {
  int modality = 0;       // 01 audio-video, 02 video-only, 03 audio-only
  int vocal_channel = 0;  // 01 speech, 02 song
  int emotion = 0;        // 01 neutral .. 08 surprised
  int intensity = 0;      // 01 normal, 02 strong (none for neutral)
  int statement = 0;      // 01 "Kids are talking by the door", 02 "Dogs are sitting by the door"
  int repetition = 0;     // 01, 02
  int actor = 0;          // 01 .. 24; odd male, even female
  std::string stem;       // the name without folders and extensions

  // "neutral", "calm", "happy", "sad", "angry", "fearful", "disgust", "surprised".
  std::string EmotionName() const;
};

// Parses a RAVDESS clip name or path ("a/b/03-01-05-02-01-01-12.npz").
RavdessName ParseRavdessName(const std::string& name_or_path);

// Emotion code 1..8 -> RAVDESS's label; throws for other codes.
std::string RavdessEmotionName(int code);

struct MeadName {
  std::string subject;  // M003, W011, ...
  std::string emotion;  // canonical labels (RAVDESS's where they coincide): neutral, happy,
                        // sad, angry, fearful, disgust, surprised, contempt
  int level = 0;        // intensity level 1..3, 0 when the name has none
  std::string stem;
};

// Parses MEAD clip names as 3D MEAD releases flatten them, e.g.
// "M003_front_angry_level_1_001", "W009_sad_level_3_012", or the original
// folder layout "M003/video/front/angry/level_1/001.mp4": one subject token
// ([MW] + 3 digits), one emotion word (angry, contempt, disgusted, fear, happy,
// neutral, sad, surprised), optionally "level_N". Throws naming what is missing.
MeadName ParseMeadName(const std::string& name_or_path);

// HDTF's clip names: RD_, WDA_ or WRA_, a name, '_', digits (e.g. WDA_BarackObama_000).
bool IsHdtfName(const std::string& stem);

// Emotion label of a clip for per-emotion reports: RAVDESS names, then MEAD
// names; "" when neither parses (HDTF has no labels).
std::string EmotionOfClip(const std::string& name_or_path);

struct RavdessSplitConfig {
  int64_t validation_actor = 22;
  std::vector<int64_t> test_actors = {23, 24};
  int64_t seen_statement = 1;  // the statement held-out actors contribute to training

  template <typename V>
  void Fields(V& v) {
    v("validation_actor", validation_actor);
    v("test_actors", test_actors);
    v("seen_statement", seen_statement);
  }
  void Validate() const;
};

struct Split {
  std::vector<std::string> train, validation, test;  // the names as given, in input order
};

// The in-domain protocol over RAVDESS clip names. Throws for names that do not
// parse and for duplicates.
Split SplitRavdess(const std::vector<std::string>& names, const RavdessSplitConfig& config);

struct OutOfDomainConfig {
  RavdessSplitConfig ravdess;
  int64_t hdtf_validation_every = 20;  // every n-th HDTF clip (sorted by name) validates

  template <typename V>
  void Fields(V& v) {
    v("ravdess", ravdess);
    v("hdtf_validation_every", hdtf_validation_every);
  }
  void Validate() const;
};

// The out-of-domain protocol: train/validation from RAVDESS + HDTF, test = MEAD.
Split SplitOutOfDomain(const std::vector<std::string>& ravdess,
                       const std::vector<std::string>& hdtf, const std::vector<std::string>& mead,
                       const OutOfDomainConfig& config);

}  // namespace ethead::data

#endif  // ETHEAD_DATA_PROTOCOLS_H_
