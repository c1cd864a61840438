// The RAVDESS in-domain split, the out-of-domain split and name parsing.
#include "ethead/data/protocols.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <set>

#include "ethead/core/error.h"

namespace ethead::data {
namespace {

std::string Name(int emotion, int intensity, int statement, int repetition, int actor) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "01-01-%02d-%02d-%02d-%02d-%02d", emotion, intensity, statement,
                repetition, actor);
  return buf;
}

// The full speech corpus of 24 actors: 60 clips each (neutral has no strong
// intensity), 1440 in all.
std::vector<std::string> FullRavdess() {
  std::vector<std::string> names;
  for (int a = 1; a <= 24; ++a)
    for (int e = 1; e <= 8; ++e)
      for (int i = 1; i <= (e == 1 ? 1 : 2); ++i)
        for (int s = 1; s <= 2; ++s)
          for (int r = 1; r <= 2; ++r) names.push_back(Name(e, i, s, r, a));
  return names;
}

TEST(Ravdess, ParsesNamesAndPaths) {
  const RavdessName r = ParseRavdessName("/data/ravdess/Actor_12/03-01-05-02-01-01-12.npz");
  EXPECT_EQ(r.modality, 3);
  EXPECT_EQ(r.emotion, 5);
  EXPECT_EQ(r.EmotionName(), "angry");
  EXPECT_EQ(r.intensity, 2);
  EXPECT_EQ(r.statement, 1);
  EXPECT_EQ(r.actor, 12);
  EXPECT_EQ(r.stem, "03-01-05-02-01-01-12");
  EXPECT_EQ(ParseRavdessName("01-01-08-01-02-02-24").EmotionName(), "surprised");
}

TEST(Ravdess, BadNamesSayWhy) {
  auto message = [](const std::string& n) {
    try {
      ParseRavdessName(n);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message("clip_001.npz").find("clip_001.npz"), std::string::npos);
  EXPECT_NE(message("03-01-05-02-01-12.npz").find("6 field"), std::string::npos);
  EXPECT_NE(message("03-01-09-02-01-01-12").find("(emotion) is 09"), std::string::npos);
  EXPECT_NE(message("03-01-05-02-01-01-25").find("(actor) is 25, expected 01..24"),
            std::string::npos);
  EXPECT_NE(message("03-01-5-02-01-01-12").find("(emotion) is '5'"), std::string::npos);
  EXPECT_NE(message("03-01-01-02-01-01-12").find("neutral"), std::string::npos);
}

TEST(Ravdess, PaperSplitWithDefaultActors) {
  const auto names = FullRavdess();
  const Split s = SplitRavdess(names, {});
  // 21 actors × 60 + 3 actors × 30 (statement 01) train; 30 validate; 2 × 30 test.
  EXPECT_EQ(s.train.size(), 21u * 60 + 3 * 30);
  EXPECT_EQ(s.validation.size(), 30u);
  EXPECT_EQ(s.test.size(), 60u);
  for (const auto& n : s.validation) {
    const auto r = ParseRavdessName(n);
    EXPECT_EQ(r.actor, 22);
    EXPECT_EQ(r.statement, 2);
  }
  std::set<int> test_actors;
  for (const auto& n : s.test) {
    const auto r = ParseRavdessName(n);
    EXPECT_EQ(r.statement, 2);
    test_actors.insert(r.actor);
  }
  EXPECT_EQ(test_actors, (std::set<int>{23, 24}));
  // Test actors are seen in training, but only with statement 01.
  for (const auto& n : s.train) {
    const auto r = ParseRavdessName(n);
    if (r.actor >= 22) EXPECT_EQ(r.statement, 1) << n;
  }
  // A partition: every clip in exactly one part.
  std::set<std::string> all(s.train.begin(), s.train.end());
  all.insert(s.validation.begin(), s.validation.end());
  all.insert(s.test.begin(), s.test.end());
  EXPECT_EQ(all.size(), names.size());
}

TEST(Ravdess, ConfigurableActorsAndErrors) {
  RavdessSplitConfig c;
  c.validation_actor = 1;
  c.test_actors = {2, 3};
  const Split s = SplitRavdess(FullRavdess(), c);
  EXPECT_EQ(ParseRavdessName(s.validation[0]).actor, 1);
  c.test_actors = {1};
  EXPECT_THROW(SplitRavdess({}, c), Error);
  c.test_actors = {25};
  EXPECT_THROW(SplitRavdess({}, c), Error);
  EXPECT_THROW(SplitRavdess({Name(2, 1, 1, 1, 1), Name(2, 1, 1, 1, 1)}, {}), Error);
  try {
    SplitRavdess({Name(2, 1, 1, 1, 1), "bad.npz"}, {});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.npz"), std::string::npos);
  }
}

TEST(Mead, ParsesCommonLayouts) {
  const MeadName a = ParseMeadName("M003_front_angry_level_1_001.npz");
  EXPECT_EQ(a.subject, "M003");
  EXPECT_EQ(a.emotion, "angry");
  EXPECT_EQ(a.level, 1);
  const MeadName b = ParseMeadName("/mead/W011/video/front/disgusted/level_3/012.mp4");
  EXPECT_EQ(b.subject, "W011");
  EXPECT_EQ(b.emotion, "disgust");
  EXPECT_EQ(b.level, 3);
  EXPECT_EQ(ParseMeadName("M030_fear_level2_003").emotion, "fearful");
  EXPECT_THROW(ParseMeadName("angry_level_1_001"), Error);
  EXPECT_THROW(ParseMeadName("M003_level_1_001"), Error);
  EXPECT_THROW(ParseMeadName("M003_sad_happy_001"), Error);
  EXPECT_EQ(EmotionOfClip("03-01-04-01-01-01-01.npz"), "sad");
  EXPECT_EQ(EmotionOfClip("M003_front_contempt_level_1_001"), "contempt");
  EXPECT_EQ(EmotionOfClip("WDA_BarackObama_000"), "");
}

TEST(OutOfDomain, TrainValidateOnRavdessHdtfTestOnMead) {
  const auto ravdess = FullRavdess();
  std::vector<std::string> hdtf;
  for (int i = 0; i < 40; ++i) hdtf.push_back("WRA_Speaker" + std::to_string(100 + i));
  const std::vector<std::string> mead = {"M003_front_angry_level_1_001",
                                         "W009_front_sad_level_3_012"};
  OutOfDomainConfig c;
  c.hdtf_validation_every = 10;
  const Split s = SplitOutOfDomain(ravdess, hdtf, mead, c);
  EXPECT_EQ(s.test, mead);
  EXPECT_EQ(s.validation.size(), 30u + 4u);
  EXPECT_EQ(s.train.size(), ravdess.size() - 30 + 36);
  EXPECT_THROW(SplitOutOfDomain(ravdess, hdtf, {"not_mead"}, c), Error);
  EXPECT_THROW(SplitOutOfDomain(ravdess, {"x", "x"}, mead, c), Error);
  c.hdtf_validation_every = 0;
  EXPECT_THROW(SplitOutOfDomain(ravdess, hdtf, mead, c), Error);
}

}  // namespace
}  // namespace ethead::data
