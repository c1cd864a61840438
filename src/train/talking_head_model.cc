#include "ethead/train/talking_head_model.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/checkpoint.h"

namespace ethead::train {

void FlameSource::Validate() const {
  ETHEAD_CHECK(!model.empty(), "model: a FLAME .npz path or \"synthetic\"");
  ETHEAD_CHECK(!regions.empty(), "regions: a regions .npz path or \"synthetic\"");
}

flame::FlameModel FlameSource::LoadModel() const {
  if (model == "synthetic")
    return flame::FlameModel::FromArrays(
        flame::MakeSyntheticFlame(static_cast<uint64_t>(synthetic_seed)).model,
        "synthetic FLAME model");
  return flame::FlameModel::Load(model);
}

flame::FlameRegions FlameSource::LoadRegions(int64_t num_vertices) const {
  if (regions == "synthetic")
    return flame::FlameRegions(
        flame::MakeSyntheticFlame(static_cast<uint64_t>(synthetic_seed)).regions,
        "synthetic FLAME regions", num_vertices);
  return flame::FlameRegions::Load(regions, num_vertices);
}

diffusion::DenoiserConfig TalkingHeadConfig::FaceDefaults() {
  diffusion::DenoiserConfig c;
  c.motion_dim = flame::kNumExpression + 1;
  return c;
}

diffusion::DenoiserConfig TalkingHeadConfig::HeadDefaults() {
  diffusion::DenoiserConfig c;
  c.motion_dim = 6;
  c.cond_motion_dim = flame::kNumExpression + 1;
  return c;
}

void TalkingHeadConfig::Validate() const {
  ETHEAD_CHECK(jaw_dims == 1 || jaw_dims == 3, "jaw_dims: 1 (pitch) or 3, got ", jaw_dims);
  ETHEAD_CHECK(face.motion_dim == flame::kNumExpression + jaw_dims, "face.motion_dim: must be ",
               flame::kNumExpression + jaw_dims, " (50 expression + jaw_dims ", jaw_dims, "), got ",
               face.motion_dim);
  ETHEAD_CHECK(face.cond_motion_dim == 0, "face.cond_motion_dim: the face generator takes no ",
               "motion condition, got ", face.cond_motion_dim);
  ETHEAD_CHECK(head.motion_dim == 6, "head.motion_dim: must be 6 (6D rotation), got ",
               head.motion_dim);
  ETHEAD_CHECK(head.cond_motion_dim == face.motion_dim, "head.cond_motion_dim: must equal ",
               "face.motion_dim (", face.motion_dim, "), got ", head.cond_motion_dim);
  ETHEAD_CHECK(face.window == head.window && face.prefix == head.prefix,
               "face and head windows differ");
  ETHEAD_CHECK(face.num_steps == schedule.num_steps && head.num_steps == schedule.num_steps,
               "face.num_steps, head.num_steps and schedule.num_steps must agree (", face.num_steps,
               ", ", head.num_steps, ", ", schedule.num_steps, ")");
  ETHEAD_CHECK(face.shape_dim == flame::kNumShape && head.shape_dim == flame::kNumShape,
               "shape_dim: must be ", flame::kNumShape);
}

void TalkingHeadConfig::SetFeatureDims(int64_t content_dim, int64_t emotion_dim) {
  face.content_dim = head.content_dim = content_dim;
  face.emotion_dim = head.emotion_dim = emotion_dim;
}

TalkingHeadModel::TalkingHeadModel(TalkingHeadConfig config, data::MotionStats stats)
    : config_(std::move(config)), stats_(std::move(stats)) {
  config_.Validate();
  ETHEAD_CHECK(stats_.face_mean.defined() && stats_.face_mean.numel() == config_.face.motion_dim,
               "motion statistics of ", stats_.face_mean.defined() ? stats_.face_mean.numel() : 0,
               " face channels, the model has ", config_.face.motion_dim);
  generator_ = diffusion::TalkingHeadGenerator(config_.face, config_.head, config_.schedule);
}

io::TensorMap TalkingHeadModel::Tensors() const {
  io::TensorMap m;
  for (const auto& p : generator_->named_parameters()) m[p.key()] = p.value().detach().cpu();
  for (const auto& b : generator_->named_buffers()) m[b.key()] = b.value().detach().cpu();
  stats_.Save(m);
  return m;
}

void TalkingHeadModel::LoadTensors(const io::TensorMap& tensors, const std::string& origin) {
  at::NoGradGuard no_grad;
  auto copy = [&](const std::string& name, at::Tensor& dst) {
    auto it = tensors.find(name);
    ETHEAD_CHECK(it != tensors.end(), origin, ": no tensor '", name,
                 "' (a checkpoint of another model?)");
    ETHEAD_CHECK(it->second.sizes() == dst.sizes(), origin, ": '", name, "' has shape ",
                 it->second.sizes(), ", the model built from its config.json expects ",
                 dst.sizes());
    dst.copy_(it->second);
  };
  for (auto& p : generator_->named_parameters()) copy(p.key(), p.value());
  for (auto& b : generator_->named_buffers()) copy(b.key(), b.value());
  const c10::Device device = stats_.face_mean.device();
  stats_ = data::MotionStats::Load(tensors, origin).To(device);
  ETHEAD_CHECK(stats_.face_mean.numel() == config_.face.motion_dim, origin,
               ": statistics of another face motion size");
}

void TalkingHeadModel::To(const c10::Device& device) {
  generator_->to(device);
  stats_ = stats_.To(device);
}

TalkingHeadModel TalkingHeadModel::Load(const std::string& dir, const c10::Device& device) {
  const io::Checkpoint ckpt = io::LoadCheckpoint(dir, /*with_optimizer=*/false);
  ETHEAD_CHECK(ckpt.config.contains("model"), "checkpoint '", dir,
               "': config.json has no \"model\" section (not a talking-head checkpoint)");
  TalkingHeadConfig config = WithContext("checkpoint '" + dir + "' config.json", [&] {
    return FromJson<TalkingHeadConfig>(ckpt.config["model"], "model");
  });
  TalkingHeadModel model(config, data::MotionStats::Load(ckpt.model, dir + "/model.safetensors"));
  model.LoadTensors(ckpt.model, dir + "/model.safetensors");
  for (const auto& [name, t] : ckpt.model)
    if (name.rfind("backbones.", 0) == 0) model.backbone_tensors_[name] = t;
  model.To(device);
  model.generator()->eval();
  return model;
}

FlameMotion TalkingHeadModel::ToFlame(const at::Tensor& face, const at::Tensor& head) const {
  const at::Tensor f = stats_.DenormaliseFace(face.to(at::kFloat));
  const at::Tensor h = stats_.DenormaliseHead(head.to(at::kFloat));
  FlameMotion m;
  m.exp = f.narrow(-1, 0, flame::kNumExpression);
  at::Tensor jaw = f.narrow(-1, flame::kNumExpression, config_.jaw_dims);
  if (config_.jaw_dims == 1) jaw = at::cat({jaw, at::zeros_like(jaw), at::zeros_like(jaw)}, -1);
  m.jaw = jaw;
  m.neck = flame::MatrixToAxisAngle(flame::SixDToMatrix(h));
  return m;
}

}  // namespace ethead::train
