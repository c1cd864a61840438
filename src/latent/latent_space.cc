#include "ethead/latent/latent_space.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <filesystem>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/safetensors.h"
#include "ethead/io/state_dict.h"
#include "ethead/mase/config.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/nn/linear.h"
#include "ethead/nn/vit.h"

namespace ethead::latent {
namespace fs = std::filesystem;

namespace {

at::Tensor UnitNorm(const at::Tensor& x) {
  return x / x.norm(2, {-1}, /*keepdim=*/true).clamp_min(1e-12);
}

}  // namespace

MotionEncoderImpl::MotionEncoderImpl(const LatentConfig& c, int64_t input_dim_)
    : config(c), input_dim(input_dim_) {
  reset();
}

void MotionEncoderImpl::reset() {
  config.Validate();
  ETHEAD_CHECK(config.speech_dim.has_value(),
               "latent: speech_dim is unset (the speech encoder's width)");
  ETHEAD_CHECK(input_dim >= 1, "latent: input_dim must be >= 1, got ", input_dim);
  const int64_t w = config.width;
  mean = register_buffer("mean", at::zeros({input_dim}));
  std = register_buffer("std", at::ones({input_dim}));
  in_proj = register_module("in_proj", torch::nn::Linear(input_dim, w));
  // ViT's learned position embedding, trunc-normal(0.02) in timm; normal(0.02) here.
  pos = register_parameter("pos", at::randn({config.window, w}) * 0.02);
  blocks = register_module("blocks", torch::nn::ModuleList());
  for (int64_t i = 0; i < config.depth; ++i)
    blocks->push_back(
        nn::VitBlock(nn::VitBlockOptions(w, config.heads).mlp_ratio(config.mlp_ratio)));
  norm = register_module("norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({w}).eps(1e-6)));
  out_proj = register_module("out_proj", torch::nn::Linear(w, *config.speech_dim));
}

void MotionEncoderImpl::SetStats(const at::Tensor& m, const at::Tensor& s) {
  ETHEAD_CHECK(m.numel() == input_dim && s.numel() == input_dim, "latent: statistics of ",
               m.numel(), " and ", s.numel(), " channels for an encoder of ", input_dim);
  c10::NoGradGuard no_grad;
  mean.copy_(m.reshape({input_dim}));
  std.copy_(s.reshape({input_dim}));
}

at::Tensor MotionEncoderImpl::forward(const at::Tensor& x) {
  ETHEAD_CHECK(x.dim() == 3 && x.size(2) == input_dim, "motion encoder: input must be (B, T, ",
               input_dim, "), got ", x.sizes());
  const int64_t t = x.size(1);
  ETHEAD_CHECK(t >= 1 && t <= config.window, "motion encoder: ", t, " frames; a window holds 1 to ",
               config.window);
  at::Tensor h = nn::Linear(in_proj, (x.to(mean.scalar_type()) - mean) / std) + pos.narrow(0, 0, t);
  for (const auto& b : *blocks) h = b->as<nn::VitBlock>()->forward(h);
  return UnitNorm(nn::Linear(out_proj, norm(h).mean(1)));
}

at::Tensor PoolSpeech(const at::Tensor& mase_frames) {
  ETHEAD_CHECK(mase_frames.dim() == 3 && mase_frames.size(1) >= 1,
               "speech features must be (B, T, D) with T >= 1, got ", mase_frames.sizes());
  return UnitNorm(mase_frames.mean(1));
}

at::Tensor InfoNce(const at::Tensor& a, const at::Tensor& b, double temperature) {
  ETHEAD_CHECK(a.dim() == 2 && a.sizes() == b.sizes(), "InfoNCE: embeddings must be (B, D) of ",
               "one shape, got ", a.sizes(), " and ", b.sizes());
  const at::Tensor logits = a.matmul(b.t()) / temperature;
  const at::Tensor labels = at::arange(a.size(0), a.options().dtype(at::kLong));
  return (at::cross_entropy_loss(logits, labels) + at::cross_entropy_loss(logits.t(), labels)) /
         2.0;
}

at::Tensor RetrievalTopK(const at::Tensor& query, const at::Tensor& keys, int64_t k) {
  ETHEAD_CHECK(query.dim() == 2 && query.sizes() == keys.sizes(),
               "retrieval: embeddings must be (B, D) of one shape, got ", query.sizes(), " and ",
               keys.sizes());
  const at::Tensor sim = query.matmul(keys.t());
  const at::Tensor rank = sim.ge(sim.diagonal().unsqueeze(1)).sum(1);  // 1 = the best
  return rank.le(k).to(at::kFloat).mean();
}

LatentSpace::LatentSpace(const LatentConfig& config, std::string encoder_fingerprint,
                         c10::Device device)
    : config_(config), fingerprint_(std::move(encoder_fingerprint)), device_(device) {
  config_.Validate();
  ETHEAD_CHECK(config_.speech_dim.has_value(),
               "latent: speech_dim is unset (the speech encoder's width)");
  face_ = MotionEncoder(config_, config_.face_dim());
  head_ = MotionEncoder(config_, LatentConfig::kHeadDim);
  face_->to(device_);
  head_->to(device_);
  speech_mean_ = at::zeros({dim()}, at::TensorOptions().device(device_));
  speech_std_ = at::ones({dim()}, at::TensorOptions().device(device_));
  Freeze();
}

void LatentSpace::SetSpeechStats(const at::Tensor& mean, const at::Tensor& std) {
  ETHEAD_CHECK(mean.numel() == dim() && std.numel() == dim(), "latent: speech statistics of ",
               mean.numel(), " and ", std.numel(), " channels for a space of ", dim());
  speech_mean_.copy_(mean.reshape({dim()}));
  speech_std_.copy_(std.reshape({dim()}));
}

void LatentSpace::Freeze() {
  for (auto* m : {face_.get(), head_.get()}) {
    for (auto& p : m->parameters()) p.set_requires_grad(false);
    m->eval();
  }
}

LatentSpace LatentSpace::Load(const std::string& path, c10::Device device) {
  const std::string dir = io::ResolveCheckpoint(path);
  const std::string file = (fs::path(dir) / "config.json").string();
  const Json j = LoadJsonFile(file);
  ETHEAD_CHECK(j.is_object() && j.contains("model") && j["model"].is_object(), "'", file,
               "': no \"model\" object (a train-latent checkpoint)");
  ETHEAD_CHECK(j.contains("encoder") && j["encoder"].is_object() &&
                   j["encoder"].contains("fingerprint") && j["encoder"]["fingerprint"].is_string(),
               "'", file, "': no \"encoder.fingerprint\" string (a train-latent checkpoint)");
  const LatentConfig config =
      WithContext("'" + file + "'", [&] { return FromJson<LatentConfig>(j["model"], "model"); });
  ETHEAD_CHECK(config.speech_dim.has_value(), "'", file, "': model.speech_dim is null");
  LatentSpace space(config, j["encoder"]["fingerprint"].get<std::string>(), device);
  const std::string weights = (fs::path(dir) / "model.safetensors").string();
  space.LoadState(io::LoadSafeTensors(weights), weights);
  space.source_ = dir;
  return space;
}

at::Tensor LatentSpace::Speech(const at::Tensor& mase_frames) const {
  ETHEAD_CHECK(mase_frames.dim() == 3 && mase_frames.size(2) == dim(),
               "latent space: speech features must be (B, T, ", dim(), "), got ",
               mase_frames.sizes());
  const at::Tensor m = mase_frames.to(device_, at::kFloat).mean(1);
  if (!config_.speech_standardise) return UnitNorm(m);
  return UnitNorm((m - speech_mean_) / speech_std_);
}

at::Tensor LatentSpace::Face(const at::Tensor& face) const {
  return face_.ptr()->forward(face.to(device_));
}

at::Tensor LatentSpace::Head(const at::Tensor& head6d) const {
  return head_.ptr()->forward(head6d.to(device_));
}

at::Tensor LatentSpace::EmoLoss(const at::Tensor& mase_frames, const at::Tensor& face,
                                const at::Tensor& head) const {
  ETHEAD_CHECK(mase_frames.dim() == 3 && face.dim() == 3 && head.dim() == 3 &&
                   mase_frames.size(0) == face.size(0) && face.size(0) == head.size(0) &&
                   mase_frames.size(1) == face.size(1) && face.size(1) == head.size(1),
               "L_emo: speech ", mase_frames.sizes(), ", face ", face.sizes(), " and head ",
               head.sizes(), " must share (B, T)");
  const at::Tensor sp = Speech(mase_frames);
  const at::Tensor fm = Face(face), hm = Head(head);
  return (2.0 - (sp * fm).sum(-1) - (sp * hm).sum(-1)).mean();
}

void LatentSpace::RequireEncoder(const std::string& mase_dir) const {
  const std::string fp = mase::EncoderFingerprint(mase_dir);
  const std::string own =
      source_.empty() ? std::string("this latent space")
                      : "latent space '" + (fs::path(source_) / "config.json").string() + "'";
  ETHEAD_CHECK(fp == fingerprint_, own, " was trained against the speech encoder ", fingerprint_,
               ", but '", (fs::path(mase_dir) / "model.safetensors").string(), "' is ", fp,
               ": use the encoder it was trained with, or train-latent again with --encoder ",
               mase_dir);
}

io::TensorMap LatentSpace::State() const {
  io::NamedTensors t = io::ModuleTensors(*face_, "face.");
  for (auto& p : io::ModuleTensors(*head_, "head.")) t.push_back(std::move(p));
  t.emplace_back("speech.mean", speech_mean_);
  t.emplace_back("speech.std", speech_std_);
  return io::StateOf(t);
}

void LatentSpace::LoadState(const io::TensorMap& state, const std::string& source) {
  io::LoadState(io::Targets(State()), state, source);
}

}  // namespace ethead::latent
