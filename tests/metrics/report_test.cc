// The report: JSON fields, the Markdown table in the paper's units, per-emotion
// subsets and configuration errors.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include "ethead/core/error.h"
#include "ethead/metrics/evaluator.h"

namespace ethead::metrics {
namespace {

SequenceSample Sample(const std::string& name, const std::string& emotion, int64_t t,
                      double offset) {
  SequenceSample s;
  s.name = name;
  s.emotion = emotion;
  s.templ = at::zeros({4, 3}, at::kDouble);
  s.gt_vertices = at::zeros({t, 4, 3}, at::kDouble);
  s.pred_vertices = at::zeros({t, 4, 3}, at::kDouble);
  // Vertex 0 (a lip vertex) is off by `offset` metres along x in every frame.
  s.pred_vertices.select(1, 0).select(1, 0).fill_(offset);
  return s;
}

Regions FourVertexRegions() {
  Regions r;
  r.lips = at::tensor({0, 1}, at::kLong);
  r.upper = at::tensor({2, 3}, at::kLong);
  return r;
}

TEST(Report, PooledFramesPerEmotionAndUnits) {
  MetricsConfig c;
  c.per_emotion = true;
  Evaluator ev(c, FourVertexRegions());
  ev.Add(Sample("a", "happy", 10, 0.001));  // error² 1e-6 in 10 frames
  ev.Add(Sample("b", "sad", 30, 0.002));    // error² 4e-6 in 30 frames
  const MetricsReport rep = ev.Finish();
  // Pooled over frames: (10·1e-6 + 30·4e-6) / 40, not the mean of sequence means.
  EXPECT_NEAR(*rep.all.lve, (10 * 1e-6 + 30 * 4e-6) / 40, 1e-18);
  EXPECT_EQ(*rep.all.eve, 0.0);
  ASSERT_EQ(rep.per_emotion.size(), 2u);
  EXPECT_NEAR(*rep.per_emotion.at("happy").lve, 1e-6, 1e-18);
  EXPECT_NEAR(*rep.per_emotion.at("sad").lve, 4e-6, 1e-18);
  EXPECT_FALSE(rep.all.ba.has_value());

  const Json j = rep.ToJson();
  EXPECT_EQ(j["all"]["frames"], 40);
  EXPECT_EQ(j["all"]["sequences"], 2);
  EXPECT_TRUE(j["all"]["ba"].is_null());
  EXPECT_NEAR(j["per_emotion"]["sad"]["lve"].get<double>(), 4e-6, 1e-18);
  EXPECT_EQ(j["config"]["fdd_signed"], false);

  const std::string md = rep.ToMarkdown();
  EXPECT_NE(md.find("LVE (×1e-5)"), std::string::npos) << md;
  EXPECT_NE(md.find("FID_k (×1e-2)"), std::string::npos);
  // 3.25e-6 m² = 0.325 × 1e-5.
  EXPECT_NE(md.find("| all | 2 | 40 | 0.3250 | 0.0000 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| sad | 1 | 30 | 0.4000 |"), std::string::npos) << md;
}

TEST(Report, ConfigValidationAndJsonRoundTrip) {
  MetricsConfig c;
  c.beat_average_over = "music";
  EXPECT_THROW(c.Validate(), Error);
  c = MetricsConfig{};
  c.length_policy = "pad";
  EXPECT_THROW(Evaluator(c, FourVertexRegions()), Error);
  const MetricsConfig back = FromJson<MetricsConfig>(
      ParseJson(R"({"fdd_signed": true, "kinetic_frame_time": 0.02})", "test"));
  EXPECT_TRUE(back.fdd_signed);
  EXPECT_DOUBLE_EQ(back.kinetic_frame_time, 0.02);
  EXPECT_THROW(FromJson<MetricsConfig>(ParseJson(R"({"fdd_sign": true})", "test")), Error);
}

TEST(Report, EmptyAndDuplicateSequences) {
  Evaluator ev({}, FourVertexRegions());
  EXPECT_THROW(ev.Finish(), Error);
  ev.Add(Sample("a", "", 3, 0.0));
  EXPECT_THROW(ev.Add(Sample("a", "", 3, 0.0)), Error);
  SequenceSample missing = Sample("b", "", 3, 0.0);
  missing.templ = at::Tensor();
  EXPECT_THROW(ev.Add(missing), Error);
}

}  // namespace
}  // namespace ethead::metrics
