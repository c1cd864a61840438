// The paper's fine-tuning mode (train.backbones "finetune") on the tiny
// WavLM and emotion2vec fixtures: what trains and what stays fixed, resume,
// and inference with the tuned weights.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "common/test_util.h"
#include "common/tiny_run_config.h"
#include "ethead/backbones/embed.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/safetensors.h"
#include "ethead/pipeline/talking_head.h"
#include "ethead/train/trainer.h"

namespace ethead::train {
namespace {

using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kWavLM = "tests/backbones/fixtures/wavlm_group_postln.safetensors";
const std::string kEmotion2vec = "tests/backbones/fixtures/emotion2vec_tiny.safetensors";

RunConfig FineTuneConfig() {
  RunConfig c = ethead::testing::TinyRunConfig();
  c.model.features.content = "wavlm";
  c.model.features.emotion = "emotion2vec";
  c.model.features.wavlm_weights = SourcePath(kWavLM);
  c.model.features.emotion2vec_weights = SourcePath(kEmotion2vec);
  c.train.steps = 4;
  c.train.log_every = 1;
  c.train.checkpoint_every = 2;
  c.train.backbones = "finetune";
  c.train.emotion2vec_blocks = 1;  // of the fixture's 3
  c.train.optimizer.lr = 1e-3;
  c.train.optimizer.warmup_steps = 0;
  return c;
}

io::TensorMap Published(const std::string& model, const std::string& weights) {
  backbones::EmbedOptions o;
  o.model = model;
  o.weights = SourcePath(weights);
  o.device = "cpu";
  return backbones::Embedder(o).State("");
}

TEST(FineTune, TrainsTheTransformerAndTheLastBlocksOnly) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir.Path("data") + " 6 3 1.5 2.5")));
  RunConfig c = FineTuneConfig();
  TrainOptions o;
  o.data = dir.Path("data");
  o.val = dir.Path("data");  // validation recomputes its features with the tuned backbones
  o.output = dir.Path("run");
  c.train.val_clips = 2;
  c.train.validate_every = 4;
  c.train.val_sampler.sampling_steps = 2;
  const RunResult r = Train(c, o);
  EXPECT_EQ(r.final_step, 4);
  EXPECT_TRUE(r.last_val.contains("metrics")) << r.last_val.dump();
  const auto ck = io::LoadCheckpoint(io::ResolveCheckpoint(dir.Path("run")));
  auto changed = [&](const io::TensorMap& before, const std::string& prefix,
                     const std::string& name) {
    const auto it = ck.model.find(prefix + name);
    EXPECT_NE(it, ck.model.end()) << prefix + name;
    return it != ck.model.end() && !at::equal(it->second, before.at(name));
  };
  const auto wavlm = Published("wavlm", kWavLM), e2v = Published("emotion2vec", kEmotion2vec);
  int64_t trained = 0, fixed = 0;
  for (const auto& [name, t] : wavlm) {
    const bool moved = changed(wavlm, model::kContentBackbonePrefix, name);
    if (name.rfind("feature_extractor.", 0) == 0) {
      EXPECT_FALSE(moved) << "the convolutional feature extractor stays fixed: " << name;
      ++fixed;
    } else if (name.rfind("encoder.layers.", 0) == 0 && name.find("weight") != std::string::npos) {
      EXPECT_TRUE(moved) << "the Transformer trains: " << name;
      ++trained;
    }
  }
  for (const auto& [name, t] : e2v) {
    if (name.rfind("blocks.", 0) != 0) {
      EXPECT_FALSE(changed(e2v, model::kEmotionBackbonePrefix, name)) << name;
      ++fixed;
    } else if (name.rfind("blocks.2.", 0) == 0 && name.find("weight") != std::string::npos) {
      EXPECT_TRUE(changed(e2v, model::kEmotionBackbonePrefix, name))
          << "the last block trains: " << name;
      ++trained;
    } else if (name.rfind("blocks.0.", 0) == 0) {
      EXPECT_FALSE(changed(e2v, model::kEmotionBackbonePrefix, name)) << "blocks before it do not";
    }
  }
  EXPECT_GT(trained, 10);
  EXPECT_GT(fixed, 10);

  // Stopped at step 2 and resumed: the same weights, backbones included.
  TrainOptions h = o;
  h.output = dir.Path("half");
  RunConfig half = c;
  half.train.steps = 2;
  Train(half, h);
  h.resume = true;
  EXPECT_EQ(Train(c, h).start_step, 2);
  const auto resumed = io::LoadCheckpoint(io::ResolveCheckpoint(dir.Path("half")));
  ASSERT_EQ(resumed.model.size(), ck.model.size());
  for (const auto& [k, v] : ck.model) EXPECT_TRUE(at::equal(v, resumed.model.at(k))) << k;

  // Inference uses the tuned backbones: without them (the published weights)
  // the same checkpoint, seed and sampler give another result.
  const std::string tuned = io::ResolveCheckpoint(dir.Path("run"));
  const std::string plain = dir.Path("plain");
  std::filesystem::copy(tuned, plain);
  io::TensorMap generators;
  for (const auto& [k, v] : ck.model)
    if (k.rfind("backbones.", 0) != 0) generators[k] = v;
  io::SaveSafeTensors(plain + "/model.safetensors", generators);
  pipeline::InferenceOptions io;
  io.device = "cpu";
  io.sampler.kind = "ddim";
  io.sampler.sampling_steps = 3;
  std::vector<float> audio(24000);
  for (size_t i = 0; i < audio.size(); ++i)
    audio[i] = 0.3f * static_cast<float>(std::sin(0.05 * i) * std::sin(0.0004 * i));
  const auto a = pipeline::TalkingHead(tuned, io).Generate(audio.data(), 24000, 16000);
  const auto b = pipeline::TalkingHead(plain, io).Generate(audio.data(), 24000, 16000);
  const auto a2 = pipeline::TalkingHead(tuned, io).Generate(audio.data(), 24000, 16000);
  EXPECT_TRUE(at::equal(a.sequence.exp, a2.sequence.exp));
  EXPECT_FALSE(at::allclose(a.sequence.exp, b.sequence.exp, 1e-6, 1e-7));
}

TEST(FineTune, ErrorsNameTheProblem) {
  TempDir dir;
  ASSERT_TRUE(Succeeded(RunPython("train/make_clips.py", dir.Path("data") + " 2 3 1.5 2.0")));
  RunConfig c = FineTuneConfig();
  c.model.features.content = "mel";
  c.model.features.emotion = "prosody";
  TrainOptions o;
  o.data = dir.Path("data");
  o.output = dir.Path("run");
  try {
    Train(c, o);
    ADD_FAILURE() << "no error";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("needs a backbone source"), std::string::npos) << e.what();
  }
  c.train.backbones = "sometimes";
  EXPECT_THROW(c.train.Validate(), std::exception);
}

}  // namespace
}  // namespace ethead::train
