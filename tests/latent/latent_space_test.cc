// The latent space against an independent torch reference written from the
// formulas (tests/latent/latent_reference.py): the motion encoders' forward,
// E_sp, L_emo, the symmetric InfoNCE, top-k retrieval and SHA-256. Face and
// Head pass gradients to their inputs and never to the frozen parameters;
// a checkpoint folder loads back to the same outputs; the encoder fingerprint
// tells two exports apart, and bad input is an error naming the file.
#include "ethead/latent/latent_space.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/core/sha256.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/npy.h"
#include "ethead/mase/speech_encoder.h"

namespace ethead::latent {
namespace {

using ethead::mase::EncoderFingerprint;
using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

LatentConfig Tiny(int64_t speech_dim = 16) {
  LatentConfig c;
  c.width = 24;
  c.heads = 4;
  c.depth = 2;
  c.window = 8;
  c.speech_dim = speech_dim;
  return c;
}

// Non-trivial statistics and weights, so that the reference sees them used.
LatentSpace RandomSpace(const LatentConfig& c) {
  torch::manual_seed(3);
  LatentSpace s(c, "sha256:test;width:16");
  s.face_encoder()->SetStats(at::randn({c.face_dim()}) * 0.1, at::rand({c.face_dim()}) + 0.5);
  s.head_encoder()->SetStats(at::randn({6}) * 0.1, at::rand({6}) + 0.5);
  s.SetSpeechStats(at::randn({16}) * 0.2, at::rand({16}) + 0.5);
  return s;
}

TEST(LatentSpace, MatchesTorchReference) {
  const LatentConfig c = Tiny();
  const LatentSpace s = RandomSpace(c);
  TempDir tmp;
  io::TensorMap in;
  for (const auto& [k, v] : s.State()) in[k] = v;
  const int64_t b = 6, t = 7;
  in["face_x"] = at::randn({b, t, c.face_dim()});
  in["head_x"] = at::randn({b, t, 6});
  in["speech"] = at::randn({b, t, 16}) + 0.3;
  const at::Tensor a = PoolSpeech(at::randn({12, 3, 16}));
  // b close to a for some rows so that the ranks vary.
  const at::Tensor bb = PoolSpeech((a + 0.8 * at::randn({12, 16})).unsqueeze(1));
  in["a"] = a;
  in["b"] = bb;
  in["heads"] = at::tensor(c.heads);
  in["depth"] = at::tensor(c.depth);
  in["tau"] = at::tensor(c.temperature);
  const std::string text = "the quick brown fox jumps over the lazy dog, 1234567890 abc";
  std::string many;
  for (int i = 0; i < 37; ++i) many += text;  // > one 64-byte block, not a multiple of it
  in["bytes"] = at::from_blob(many.data(), {int64_t(many.size())}, at::kByte).clone();
  io::WriteNpz(tmp / "in.npz", in, false);
  ASSERT_TRUE(
      Succeeded(RunPython("latent/latent_reference.py", tmp / "in.npz " + tmp / "out.npz")));
  const io::TensorMap ref = io::ReadNpz(tmp / "out.npz");
  EXPECT_ALLCLOSE(s.Face(in["face_x"]), ref.at("fm"), 1e-5, 1e-4);
  EXPECT_ALLCLOSE(s.Head(in["head_x"]), ref.at("hm"), 1e-5, 1e-4);
  EXPECT_ALLCLOSE(s.Speech(in["speech"]), ref.at("sp"), 1e-6, 1e-5);
  EXPECT_ALLCLOSE(s.EmoLoss(in["speech"], in["face_x"], in["head_x"]), ref.at("emo"), 1e-5, 1e-5);
  EXPECT_ALLCLOSE(InfoNce(a, bb, c.temperature), ref.at("infonce"), 1e-5, 1e-5);
  for (int k : {1, 5})
    EXPECT_ALLCLOSE(RetrievalTopK(a, bb, k), ref.at("top" + std::to_string(k)), 1e-6, 0)
        << "top-" << k;
  const at::Tensor hex = ref.at("sha_abc");
  EXPECT_EQ(Sha256(many), std::string(reinterpret_cast<const char*>(hex.data_ptr<uint8_t>()),
                                      size_t(hex.numel())));
  EXPECT_EQ(Sha256(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(LatentSpace, GradientsReachTheInputNotTheFrozenEncoders) {
  const LatentConfig c = Tiny();
  const LatentSpace s = RandomSpace(c);
  for (const auto& [name, t] : s.State()) EXPECT_FALSE(t.requires_grad()) << name;
  const at::Tensor face = at::randn({3, 8, c.face_dim()}).requires_grad_(true);
  const at::Tensor head = at::randn({3, 8, 6}).requires_grad_(true);
  const at::Tensor loss = s.EmoLoss(at::randn({3, 8, 16}), face, head);
  EXPECT_TRUE(loss.requires_grad());
  loss.backward();
  ASSERT_TRUE(face.grad().defined());
  ASSERT_TRUE(head.grad().defined());
  EXPECT_GT(face.grad().abs().sum().item<double>(), 0);
  EXPECT_GT(head.grad().abs().sum().item<double>(), 0);
  // Each frame of the window matters.
  EXPECT_TRUE(face.grad().abs().sum(at::IntArrayRef{0, 2}).gt(0).all().item<bool>());
  LatentSpace& m = const_cast<LatentSpace&>(s);
  for (auto* e : {&m.face_encoder(), &m.head_encoder()})
    for (const auto& p : (*e)->named_parameters()) {
      EXPECT_FALSE(p.value().requires_grad()) << p.key();
      EXPECT_FALSE(p.value().grad().defined()) << p.key();
    }
  // A finite-difference check of d L_emo / d face on one element.
  const at::Tensor sp = at::randn({1, 8, 16});
  at::Tensor f = at::randn({1, 8, c.face_dim()}, at::kDouble);
  const at::Tensor h = at::randn({1, 8, 6});
  at::Tensor fg = f.clone().to(at::kFloat).requires_grad_(true);
  s.EmoLoss(sp, fg, h).backward();
  const double eps = 1e-2;
  at::Tensor fp = f.clone(), fmn = f.clone();
  fp[0][3][2] += eps;
  fmn[0][3][2] -= eps;
  const double num = (s.EmoLoss(sp, fp.to(at::kFloat), h).item<double>() -
                      s.EmoLoss(sp, fmn.to(at::kFloat), h).item<double>()) /
                     (2 * eps);
  EXPECT_NEAR(fg.grad()[0][3][2].item<double>(), num, 2e-3 + 0.05 * std::abs(num));
}

TEST(LatentSpace, LoadsACheckpointFolderAndARunFolder) {
  const LatentConfig c = Tiny();
  const LatentSpace s = RandomSpace(c);
  TempDir tmp;
  io::Checkpoint ck;
  ck.model = s.State();
  ck.config = {{"model", ToJson(c)}, {"encoder", {{"fingerprint", s.encoder_fingerprint()}}}};
  const std::string dir = tmp / ("run/checkpoints/" + io::CheckpointDirName(5));
  io::SaveCheckpoint(dir, ck);
  const at::Tensor x = at::randn({2, 8, c.face_dim()});
  for (const std::string& path : {dir, tmp / "run"}) {
    const LatentSpace l = LatentSpace::Load(path);
    EXPECT_TRUE(at::equal(l.Face(x), s.Face(x))) << path;
    EXPECT_EQ(l.encoder_fingerprint(), s.encoder_fingerprint());
    EXPECT_EQ(l.dim(), 16);
    EXPECT_EQ(l.face_dim(), 51);
  }
  // A config.json without the encoder's identity, or with a bad key.
  ck.config.erase("encoder");
  io::SaveCheckpoint(tmp / "bad", ck);
  EXPECT_NE(ErrorOf([&] { LatentSpace::Load(tmp / "bad"); }).find("encoder.fingerprint"),
            std::string::npos);
  ck.config = {{"model", ToJson(c)}, {"encoder", {{"fingerprint", "x"}}}};
  ck.config["model"]["heads"] = 5;
  io::SaveCheckpoint(tmp / "bad2", ck);
  const std::string e = ErrorOf([&] { LatentSpace::Load(tmp / "bad2"); });
  EXPECT_NE(e.find("width"), std::string::npos) << e;
  EXPECT_NE(e.find("bad2/config.json"), std::string::npos) << e;
  // Too many frames for the window, the wrong channel count.
  EXPECT_NE(ErrorOf([&] { s.Face(at::randn({1, 9, 51})); }).find("frames"), std::string::npos);
  EXPECT_NE(ErrorOf([&] { s.Head(at::randn({1, 8, 9})); }).find("(B, T, 6)"), std::string::npos);
}

TEST(LatentSpace, FingerprintTellsEncodersApart) {
  TempDir tmp;
  const mase::MaseConfig mc = mase::LoadMaseModelConfig(SourcePath("configs/mase_tiny.json"));
  torch::manual_seed(1);
  mase::SpeechEncoder(mc).Save(tmp / "enc1");
  torch::manual_seed(2);
  mase::SpeechEncoder(mc).Save(tmp / "enc2");
  const std::string f1 = EncoderFingerprint(tmp / "enc1");
  EXPECT_EQ(f1, EncoderFingerprint(tmp / "enc1"));
  EXPECT_NE(f1, EncoderFingerprint(tmp / "enc2"));
  EXPECT_NE(f1.find(";width:" + std::to_string(mc.width)), std::string::npos) << f1;
  LatentConfig c = Tiny(mc.width);
  const LatentSpace s(c, f1);
  s.RequireEncoder(tmp / "enc1");
  const std::string e = ErrorOf([&] { s.RequireEncoder(tmp / "enc2"); });
  EXPECT_NE(e.find("enc2/model.safetensors"), std::string::npos) << e;
  EXPECT_NE(e.find(f1), std::string::npos) << e;
  EXPECT_NE(ErrorOf([&] { EncoderFingerprint(tmp / "none"); }).find("none/model.safetensors"),
            std::string::npos);
}

TEST(LatentConfig, ValidateNamesTheKey) {
  LatentConfig c;
  c.width = 100;  // not a multiple of 12 heads
  EXPECT_NE(ErrorOf([&] { c.Validate(); }).find("width"), std::string::npos);
  c = LatentConfig();
  c.temperature = 0;
  EXPECT_NE(ErrorOf([&] { c.Validate(); }).find("temperature"), std::string::npos);
  c = LatentConfig();
  c.jaw_dims = 2;
  EXPECT_NE(ErrorOf([&] { c.Validate(); }).find("jaw_dims"), std::string::npos);
  EXPECT_EQ(ToJson(FromJson<LatentConfig>(ToJson(LatentConfig()))), ToJson(LatentConfig()));
}

}  // namespace
}  // namespace ethead::latent
