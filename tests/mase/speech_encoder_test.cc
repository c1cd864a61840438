// SpeechEncoder: save / load round trip, the frame count round(N / 640) for
// lengths within one window, across windows and far beyond, the teacher's
// weights through ExtractSpeechEncoder, and clear errors for bad input.
#include "ethead/mase/speech_encoder.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/mase/self_distillation.h"

namespace ethead::mase {
namespace {

using ethead::testing::SourcePath;
using ethead::testing::TempDir;

MaseConfig Tiny() { return LoadMaseModelConfig(SourcePath("configs/mase_tiny.json")); }

std::vector<float> Noise(int64_t n) {
  at::Tensor x = at::randn({n}) * 0.1;
  return std::vector<float>(x.data_ptr<float>(), x.data_ptr<float>() + n);
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SpeechEncoder, FrameCountForManyLengths) {
  torch::manual_seed(1);
  const SpeechEncoder enc(Tiny());
  // The tiny window is 1.28 s (20,480 samples): below, at, across and far beyond it.
  for (int64_t n : {2400, 4480, 4800, 5119, 16000, 20480, 20800, 33333, 61440, 100000}) {
    const at::Tensor f = enc.Encode(Noise(n));
    const int64_t want = (2 * n + 640) / 1280;  // floor(n / 640 + 1/2)
    ASSERT_EQ(f.dim(), 2);
    EXPECT_EQ(f.size(0), want) << n << " samples";
    EXPECT_EQ(f.size(1), enc.dim());
    EXPECT_TRUE(at::isfinite(f).all().item<bool>()) << n;
    EXPECT_EQ(enc.Pooled(Noise(n)).sizes(), at::IntArrayRef({enc.dim()}));
  }
}

TEST(SpeechEncoder, PaddedPatchesAreMasked) {
  // The path Encode takes for an utterance shorter than a window: the valid
  // tokens' outputs of the audio branch and the fusion do not depend on what
  // the padded patches hold.
  torch::manual_seed(2);
  c10::NoGradGuard g;
  const MaseConfig c = Tiny();
  AudioBranch audio(c);
  Fusion fusion(c);
  const int64_t valid = 3, fp = c.FreqPatches();
  at::Tensor mel = at::randn({1, c.MelFrames(), c.audio.mel.n_mels});
  at::Tensor other = mel.clone();
  other.narrow(1, valid * c.audio.patch_time, c.MelFrames() - valid * c.audio.patch_time)
      .normal_(0, 5);
  at::Tensor pad = at::arange(c.TimePatches()).ge(valid).repeat_interleave(fp).unsqueeze(0);
  at::Tensor fpad = at::cat({at::zeros({1, 1}, at::kBool), pad}, 1);
  at::Tensor za =
      fusion->forward(audio->forward(mel, at::Tensor(), pad), at::Tensor(), at::Tensor(), fpad);
  at::Tensor zb =
      fusion->forward(audio->forward(other, at::Tensor(), pad), at::Tensor(), at::Tensor(), fpad);
  const int64_t keep = 1 + valid * fp;  // CLS and the valid patches
  EXPECT_ALLCLOSE(za.narrow(1, 0, keep), zb.narrow(1, 0, keep), 1e-5, 1e-5);
  at::Tensor zc = fusion->forward(audio->forward(other));
  EXPECT_FALSE(at::allclose(za.narrow(1, 0, keep), zc.narrow(1, 0, keep), 1e-3, 1e-3))
      << "without the padding mask the padded patches reach the valid ones";
}

TEST(SpeechEncoder, SaveLoadRoundTrip) {
  torch::manual_seed(3);
  MaseConfig c = Tiny();
  c.audio.mel_mean = -6.0;
  c.audio.mel_std = 2.5;
  const SpeechEncoder enc(c);
  TempDir dir;
  enc.Save(dir / "mase");
  const SpeechEncoder back = SpeechEncoder::Load(dir / "mase");
  EXPECT_EQ(ToJson(back.config()), ToJson(c)) << "the mel statistics travel with the weights";
  for (const auto& [name, t] : enc.State())
    EXPECT_TRUE(at::equal(t, back.State().at(name))) << name;
  const std::vector<float> x = Noise(30000);
  EXPECT_TRUE(at::equal(enc.Encode(x), back.Encode(x)));
  // Overwriting is atomic and leaves no temporary folder behind.
  enc.Save(dir / "mase");
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    entries += !e.path().empty();
  EXPECT_EQ(entries, 1);
}

TEST(SpeechEncoder, ExtractsTheTeachersWeights) {
  torch::manual_seed(4);
  SelfDistillation model(Tiny());
  {
    c10::NoGradGuard g;
    for (auto& p : model->student->parameters()) p.add_(1.0);  // student != teacher
  }
  const SpeechEncoder enc = ExtractSpeechEncoder(model);
  const io::TensorMap all = model->State();
  int n = 0;
  for (const auto& [name, t] : enc.State()) {
    EXPECT_TRUE(at::equal(t, all.at("teacher." + name))) << name;
    ++n;
  }
  EXPECT_GT(n, 20);
}

TEST(SpeechEncoder, BadInput) {
  const SpeechEncoder enc(Tiny());
  const std::string e = ErrorOf([&] { enc.Encode(Noise(2000)); });
  EXPECT_NE(e.find("one patch needs 16"), std::string::npos) << e;
  std::vector<float> nan = Noise(5000);
  nan[17] = std::nanf("");
  EXPECT_NE(ErrorOf([&] { enc.Encode(nan); }).find("non-finite"), std::string::npos);
  TempDir dir;
  EXPECT_NE(ErrorOf([&] { SpeechEncoder::Load(dir / "absent"); }).find("absent/config.json"),
            std::string::npos);
  enc.Save(dir / "enc");
  std::filesystem::remove(dir / "enc/model.safetensors");
  EXPECT_NE(ErrorOf([&] { SpeechEncoder::Load(dir / "enc"); }).find("model.safetensors"),
            std::string::npos);
}

}  // namespace
}  // namespace ethead::mase
