// ethead's attention, decoder and blocks against PyTorch's own modules on the
// same weights and inputs (the reference runs in /usr/bin/python3's torch).
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <torch/nn/init.h>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"
#include "ethead/nn/attention.h"
#include "ethead/nn/blocks.h"
#include "ethead/nn/transformer.h"

namespace ethead::nn {
namespace {

using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

void AddState(io::TensorMap& m, const std::string& prefix, const torch::nn::Module& mod) {
  for (const auto& p : mod.named_parameters()) m[prefix + p.key()] = p.value().detach();
  for (const auto& b : mod.named_buffers()) m[prefix + b.key()] = b.value().detach();
}

// float32 against float32 PyTorch: |got - want| <= atol + rtol |want|, rtol
// about one float32 rounding unit.
constexpr double kAtol = 2e-5, kRtol = 1e-7;

TEST(Nn, MatchesPyTorchModules) {
  torch::manual_seed(3);
  const int64_t E = 32, H = 4, F = 64, L = 2, B = 2, T = 6, S = 6;
  at::Tensor x = at::randn({B, T, E}), mem = at::randn({B, S, E});
  at::Tensor causal = at::ones({T, T}, at::kBool).triu(1);
  at::Tensor pad = at::zeros({B, T}, at::kBool);
  pad[1][T - 1] = true;
  pad[1][T - 2] = true;
  at::Tensor align = AlignmentMask(T);
  at::Tensor additive = at::randn({T, S});

  MultiheadAttention self_attn(MultiheadAttentionOptions(E, H));
  MultiheadAttention cross_attn(MultiheadAttentionOptions(E, H));
  auto lopt = TransformerDecoderLayerOptions(E, H).dim_feedforward(F).dropout(0.1);
  TransformerDecoder post(TransformerDecoderOptions(lopt, L)),
      pre(TransformerDecoderOptions(TransformerDecoderLayerOptions(lopt).norm_first(true), L));
  Mlp mlp(MlpOptions(E, 2 * E, 7));
  AdaLayerNorm ada(AdaLayerNormOptions(E, 10));
  torch::nn::init::normal_(ada->proj->weight, 0, 0.2);  // adaLN-Zero would make it trivial
  torch::nn::init::normal_(ada->proj->bias, 0, 0.2);
  TimestepEmbedding temb(TimestepEmbeddingOptions(500, E));
  for (torch::nn::Module* m :
       std::vector<torch::nn::Module*>{self_attn.get(), cross_attn.get(), post.get(), pre.get(),
                                       mlp.get(), ada.get(), temb.get()})
    m->eval();
  at::Tensor cond = at::randn({B, 10}), cond_frames = at::randn({B, T, 10});
  at::Tensor steps = at::tensor({0, 1, 250, 500}, at::kLong);

  io::TensorMap in{{"x", x},
                   {"mem", mem},
                   {"causal", causal},
                   {"pad", pad},
                   {"align", align},
                   {"additive", additive},
                   {"cond", cond},
                   {"cond_frames", cond_frames},
                   {"steps", steps},
                   {"E", at::tensor(E)},
                   {"H", at::tensor(H)},
                   {"F", at::tensor(F)},
                   {"L", at::tensor(L)},
                   {"steps_max", at::tensor(500)}};
  AddState(in, "self.", *self_attn);
  AddState(in, "cross.", *cross_attn);
  AddState(in, "post.", *post);
  AddState(in, "pre.", *pre);
  AddState(in, "mlp.", *mlp);
  AddState(in, "ada.", *ada);
  AddState(in, "temb.", *temb);
  TempDir dir;
  io::WriteNpz(dir / "in.npz", in);
  ASSERT_TRUE(
      Succeeded(RunPython("nn/nn_reference.py", (dir / "in.npz") + " " + (dir / "out.npz"))));
  io::TensorMap want = io::ReadNpz(dir / "out.npz");

  torch::NoGradGuard no_grad;
  EXPECT_ALLCLOSE(self_attn(x, x, x, causal, pad), want.at("self"), kAtol, kRtol)
      << "self-attention";
  EXPECT_ALLCLOSE(cross_attn(x, mem, mem, align), want.at("cross"), kAtol, kRtol)
      << "cross-attention";
  EXPECT_ALLCLOSE(cross_attn(x, mem, mem, additive), want.at("cross_add"), kAtol, kRtol)
      << "additive mask";
  EXPECT_ALLCLOSE(post(x, mem, causal, align, pad), want.at("post"), kAtol, kRtol)
      << "post-LN decoder";
  EXPECT_ALLCLOSE(pre(x, mem, causal, align, pad), want.at("pre"), kAtol, kRtol)
      << "pre-LN decoder";
  EXPECT_ALLCLOSE(mlp(x), want.at("mlp"), kAtol, kRtol) << "mlp";
  EXPECT_ALLCLOSE(ada(x, cond), want.at("ada_seq"), kAtol, kRtol) << "AdaLN per sequence";
  EXPECT_ALLCLOSE(ada(x, cond_frames), want.at("ada_frame"), kAtol, kRtol) << "AdaLN per frame";
  EXPECT_ALLCLOSE(temb->pe, want.at("pe"), 1e-5, kRtol) << "sinusoidal table";
  EXPECT_ALLCLOSE(temb(steps), want.at("temb"), kAtol, kRtol) << "timestep embedding";
}

TEST(Nn, AlignmentMaskIsolatesFrames) {
  // With the alignment mask, changing speech frame j changes only output frame j.
  torch::manual_seed(1);
  const int64_t E = 16, T = 8;
  MultiheadAttention attn(MultiheadAttentionOptions(E, 2));
  at::Tensor x = at::randn({1, T, E}), mem = at::randn({1, T, E});
  at::Tensor mem2 = mem.clone();
  mem2[0][5] += 1.0;
  torch::NoGradGuard no_grad;
  at::Tensor diff = (attn(x, mem, mem, AlignmentMask(T)) - attn(x, mem2, mem2, AlignmentMask(T)))
                        .abs()
                        .amax(-1)
                        .squeeze(0);
  for (int64_t i = 0; i < T; ++i) {
    if (i == 5) {
      EXPECT_GT(diff[i].item<float>(), 1e-3);
    } else {
      EXPECT_EQ(diff[i].item<float>(), 0.f) << "frame " << i;
    }
  }
}

TEST(Nn, AlignedCrossAttentionIsTheMaskedOne) {
  // ForwardAligned against the attention it stands for: forward with the
  // diagonal mask, in one layer and through a decoder on the same weights.
  torch::manual_seed(2);
  const int64_t E = 16, T = 9;
  MultiheadAttention attn(MultiheadAttentionOptions(E, 4));
  attn->eval();
  torch::NoGradGuard no_grad;
  const at::Tensor x = at::randn({3, T, E}), mem = at::randn({3, T, E});
  EXPECT_ALLCLOSE(attn->ForwardAligned(mem), attn(x, mem, mem, AlignmentMask(T)), 1e-6, kRtol)
      << "one layer";

  auto layer = TransformerDecoderLayerOptions(E, 4).dim_feedforward(32).dropout(0.1);
  TransformerDecoder masked(TransformerDecoderOptions(layer, 2)),
      aligned(TransformerDecoderOptions(layer, 2).aligned_memory(true));
  for (auto& p : aligned->named_parameters()) p.value().copy_(masked->named_parameters()[p.key()]);
  masked->eval();
  aligned->eval();
  const at::Tensor pad = at::arange(T).ge(T - 2).unsqueeze(0).expand({3, T});
  EXPECT_ALLCLOSE(aligned->forward(x, mem, {}, {}, pad),
                  masked->forward(x, mem, {}, AlignmentMask(T), pad), 1e-5, kRtol)
      << "decoder";
  EXPECT_THROW(aligned->forward(x, mem, {}, AlignmentMask(T)), Error);
  EXPECT_THROW(aligned->forward(x, mem.narrow(1, 0, T - 1)), Error);

  // Training: dropout keeps or zeroes each head's v_i as a whole, rescaled.
  MultiheadAttention drop(MultiheadAttentionOptions(E, 4).dropout(0.5));
  drop->out_proj->weight.copy_(at::eye(E));
  drop->out_proj->bias.zero_();
  const at::Tensor v = at::linear(mem, drop->in_proj_weight.narrow(0, 2 * E, E),
                                  drop->in_proj_bias.narrow(0, 2 * E, E))
                           .view({3, T, 4, 4});
  const at::Tensor got = drop->ForwardAligned(mem).view({3, T, 4, 4});
  const at::Tensor kept = (got - 2 * v).abs().amax(-1) <= 1e-5;
  const at::Tensor dropped = got.abs().amax(-1) == 0;
  EXPECT_TRUE(kept.logical_xor(dropped).all().item<bool>());
  const double frac = kept.to(at::kFloat).mean().item<double>();
  EXPECT_GT(frac, 0.3);
  EXPECT_LT(frac, 0.7);
}

TEST(Nn, AdaLnStartsAsPlainLayerNorm) {
  AdaLayerNorm ada(AdaLayerNormOptions(8, 3));
  at::Tensor x = at::randn({2, 4, 8});
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(at::allclose(ada(x, at::randn({2, 3})), at::layer_norm(x, {8}), 1e-6, 1e-6));
  EXPECT_THROW(ada(x, at::randn({2, 5})), Error);
}

TEST(Nn, GradientsFlowThroughAttention) {
  MultiheadAttention attn(MultiheadAttentionOptions(8, 2));
  at::Tensor x = at::randn({2, 5, 8}).requires_grad_();
  attn(x, x, x, at::ones({5, 5}, at::kBool).triu(1)).sum().backward();
  EXPECT_TRUE(x.grad().isfinite().all().item<bool>());
  EXPECT_GT(attn->in_proj_weight.grad().abs().sum().item<float>(), 0.f);
}

}  // namespace
}  // namespace ethead::nn
