// io/tensorboard.h against a reader written from the format's specification
// (tests/io/tfevents_reader.py) and CRC-32C's published check values.
#include "ethead/io/tensorboard.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "common/test_util.h"

namespace ethead::io {
namespace {

TEST(TensorBoard, Crc32cHasItsPublishedCheckValues) {
  EXPECT_EQ(Crc32c("123456789", 9), 0xE3069283u);  // the CRC catalogue's check value
  const std::string zeros(32, '\0'), ones(32, '\xff');
  EXPECT_EQ(Crc32c(zeros.data(), 32), 0x8A9136AAu);  // RFC 3720, B.4
  EXPECT_EQ(Crc32c(ones.data(), 32), 0x62A8AB43u);
  const uint32_t c = Crc32c("123456789", 9);
  EXPECT_EQ(MaskedCrc32c("123456789", 9), ((c >> 15) | (c << 17)) + 0xa282ead8u);
}

TEST(TensorBoard, ScalarsAndSessionStartsReadBackFromTheSpecification) {
  ethead::testing::TempDir dir;
  {
    EventWriter w(dir.path());
    EXPECT_EQ(w.path(), "");  // nothing written yet
    w.AddScalar("train/loss", 0.25, 1);
    w.AddRecord("val", Json{{"type", "val"},
                            {"step", 2},
                            {"seconds", 1.5},
                            {"note", "text"},
                            {"ok", true},
                            {"n", 7},
                            {"metrics", {{"lve", 3.0}, {"head", {{"fdd", -2.5}}}}}});
    w.AddRecord("train", Json{{"step", 3}, {"loss", 0.125}, {"lr", 1e-4}, {"inf", INFINITY}});
    w.SessionStart(3);  // a resume from step 2: what was at 3 is dropped
    w.AddScalar("train/loss", 0.5, 3);
    w.AddScalar("train/loss", 0.75, 1234567890123);
    EXPECT_NE(w.path().find("/events.out.tfevents."), std::string::npos) << w.path();
  }
  const auto r = ethead::testing::RunPython("io/tfevents_reader.py", dir.path());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Json got = Json::parse(r.output);
  const Json want = {{"train/loss", {{1, 0.25}, {3, 0.5}, {1234567890123, 0.75}}},
                     {"train/lr", Json::array()},  // at step 3: dropped by the start
                     {"val/n", {{2, 7.0}}},
                     {"val/seconds", {{2, 1.5}}},
                     {"val/metrics/lve", {{2, 3.0}}},
                     {"val/metrics/head/fdd", {{2, -2.5}}}};
  EXPECT_EQ(got.size(), want.size()) << got.dump();
  for (auto it = want.begin(); it != want.end(); ++it) {
    ASSERT_TRUE(got.contains(it.key())) << it.key() << " missing from " << got.dump();
    const Json& g = got[it.key()];
    ASSERT_EQ(g.size(), it->size()) << it.key() << ": " << g.dump();
    for (size_t i = 0; i < g.size(); ++i) {
      EXPECT_EQ(g[i][0].get<int64_t>(), (*it)[i][0].get<int64_t>()) << it.key();
      EXPECT_EQ(g[i][1].get<double>(), static_cast<float>((*it)[i][1].get<double>())) << it.key();
    }
  }
}

}  // namespace
}  // namespace ethead::io
