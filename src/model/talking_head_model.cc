#include "ethead/model/talking_head_model.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include "ethead/backbones/embed.h"
#include "ethead/core/error.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/state_dict.h"
#include "ethead/mase/speech_encoder.h"

namespace ethead::model {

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

int64_t TalkingHeadConfig::face_dim() const { return flame::kNumExpression + jaw_dims; }

namespace {
diffusion::DenoiserConfig InWindows(diffusion::DenoiserConfig c, const TalkingHeadConfig& m) {
  c.window = m.window;
  c.prefix = m.prefix;
  c.num_timesteps = m.schedule.num_timesteps;
  c.shape_dim = flame::kNumShape;
  return c;
}
}  // namespace

diffusion::DenoiserConfig TalkingHeadConfig::FaceDenoiser() const {
  diffusion::DenoiserConfig c = InWindows(face, *this);
  c.motion_dim = face_dim();
  c.cond_motion_dim = 0;
  return c;
}

diffusion::DenoiserConfig TalkingHeadConfig::HeadDenoiser() const {
  diffusion::DenoiserConfig c = InWindows(head, *this);
  c.motion_dim = 6;
  c.cond_motion_dim = face_dim();
  return c;
}

void TalkingHeadConfig::Validate() const {
  ETHEAD_CHECK(jaw_dims == 1 || jaw_dims == 3, "jaw_dims: 1 (pitch) or 3, got ", jaw_dims);
  ETHEAD_CHECK(window >= 1, "window: must be >= 1, got ", window);
  ETHEAD_CHECK(prefix >= 0 && prefix <= window, "prefix: must be in [0, window = ", window,
               "], got ", prefix);
  FaceDenoiser().Validate();
  HeadDenoiser().Validate();
}

void TalkingHeadConfig::SetFeatureDims(int64_t content_dim, int64_t emotion_dim,
                                       int64_t enhancement_dim) {
  face.content_dim = head.content_dim = content_dim;
  face.emotion_dim = head.emotion_dim = emotion_dim;
  face.enhancement_dim = head.enhancement_dim = enhancement_dim;
}

TalkingHeadModel::TalkingHeadModel(TalkingHeadConfig config, MotionStats stats)
    : config_(std::move(config)), stats_(std::move(stats)) {
  config_.Validate();
  ETHEAD_CHECK(stats_.face_mean.defined() && stats_.face_mean.numel() == config_.face_dim(),
               "motion statistics of ", stats_.face_mean.defined() ? stats_.face_mean.numel() : 0,
               " face channels, the model has ", config_.face_dim());
  generator_ = diffusion::TalkingHeadGenerator(config_.FaceDenoiser(), config_.HeadDenoiser(),
                                               config_.schedule);
}

io::TensorMap TalkingHeadModel::Tensors() const {
  io::TensorMap m = io::StateOf(io::ModuleTensors(*generator_), /*cpu=*/true);
  stats_.Save(m);
  if (mase_)
    for (const auto& [name, t] : mase_->State()) m[kMaseEncoderPrefix + name] = t.detach().cpu();
  return m;
}

void TalkingHeadModel::LoadTensors(const io::TensorMap& tensors, const std::string& origin) {
  // The checkpoint also holds the statistics, the MASE encoder and the
  // fine-tuned backbones: not strict.
  io::StateLoad how;
  how.strict = false;
  io::LoadState(io::ModuleTensors(*generator_), tensors, origin, how);
  const c10::Device device = stats_.face_mean.device();
  stats_ = MotionStats::Load(tensors, origin).To(device);
  ETHEAD_CHECK(stats_.face_mean.numel() == config_.face_dim(), origin,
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
  TalkingHeadModel model(config, MotionStats::Load(ckpt.model, dir + "/model.safetensors"));
  model.LoadTensors(ckpt.model, dir + "/model.safetensors");
  io::TensorMap mase_state;
  const std::string prefix = kMaseEncoderPrefix;
  for (const auto& [name, t] : ckpt.model) {
    if (name.rfind("backbones.", 0) == 0) model.backbone_tensors_[name] = t;
    if (name.rfind(prefix, 0) == 0) mase_state[name.substr(prefix.size())] = t;
  }
  if (config.features.uses_mase()) {
    ETHEAD_CHECK(config.features.mase_model.has_value() && !mase_state.empty(), "checkpoint '", dir,
                 "': the model reads MASE features (features.mase_encoder '",
                 config.features.mase_encoder,
                 "') but the checkpoint holds no encoder (features.mase_model and the ", prefix,
                 "* tensors of model.safetensors)");
    // On the model's device: a GPU model's MASE features are a GPU encoder's (on the CPU
    // they took most of a streamed window's time).
    auto enc = std::make_shared<mase::SpeechEncoder>(*config.features.mase_model, device);
    enc->LoadState(mase_state, dir + "/model.safetensors");
    model.mase_ = std::move(enc);
  }
  model.origin_ = dir;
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

std::unique_ptr<SpeechFeaturizer> TalkingHeadModel::MakeFeaturizer(
    const std::string& device) const {
  // A checkpoint's own MASE encoder, else the export folder of the config.
  auto featurizer = std::make_unique<SpeechFeaturizer>(config_.features, device, mase_);
  const std::string origin = origin_.empty() ? "model" : "checkpoint '" + origin_ + "'";
  // A fine-tuned run's backbones replace the published weights.
  auto has = [&](const char* prefix) {
    auto it = backbone_tensors_.lower_bound(prefix);
    return it != backbone_tensors_.end() && it->first.rfind(prefix, 0) == 0;
  };
  const std::string weights = origin_ + "/model.safetensors";
  if (auto* e = featurizer->content_backbone(); e && has(kContentBackbonePrefix))
    e->LoadState(backbone_tensors_, kContentBackbonePrefix, weights);
  if (auto* e = featurizer->emotion_backbone(); e && has(kEmotionBackbonePrefix))
    e->LoadState(backbone_tensors_, kEmotionBackbonePrefix, weights);
  ETHEAD_CHECK(featurizer->content_dim() == config_.face.content_dim &&
                   featurizer->emotion_dim() == config_.face.emotion_dim &&
                   featurizer->enhancement_dim() == config_.face.enhancement_dim,
               origin, ": its features are ", config_.face.content_dim, " + ",
               config_.face.emotion_dim, " + ", config_.face.enhancement_dim,
               " wide (content + emotion + enhancement), the configured sources give ",
               featurizer->content_dim(), " + ", featurizer->emotion_dim(), " + ",
               featurizer->enhancement_dim());
  return featurizer;
}

std::vector<flame::FlameSequence> TalkingHeadModel::SampleSequences(
    const std::vector<UtteranceInputs>& batch, const diffusion::SamplerConfig& sampler,
    const diffusion::SampleOptions& options) {
  ETHEAD_CHECK(!batch.empty(), "SampleSequences: an empty batch");
  const c10::Device device = stats_.face_mean.device();
  int64_t n = 0;
  for (const auto& u : batch) n = std::max(n, u.content.size(0));
  // Shorter utterances repeat their last frame; `lengths` masks those frames.
  auto pad = [n](const at::Tensor& x) {
    const int64_t t = x.size(0);
    return t == n ? x : at::cat({x, x.narrow(0, t - 1, 1).expand({n - t, x.size(1)})}, 0);
  };
  std::vector<at::Tensor> content, emotion, enhancement, shape;
  std::vector<int64_t> lengths;
  const bool enhanced = config_.face.enhancement_dim > 0;
  for (const auto& u : batch) {
    content.push_back(pad(u.content));
    emotion.push_back(pad(u.emotion));
    if (enhanced) {
      ETHEAD_CHECK(u.enhancement.defined() && u.enhancement.dim() == 2 &&
                       u.enhancement.size(0) == u.content.size(0) &&
                       u.enhancement.size(1) == config_.face.enhancement_dim,
                   "SampleSequences: the model needs enhancement features (T, ",
                   config_.face.enhancement_dim, ")");
      enhancement.push_back(pad(u.enhancement));
    }
    shape.push_back(u.shape);
    lengths.push_back(u.content.size(0));
  }
  diffusion::SpeechFeatures sp;
  sp.content = at::stack(content).to(device);
  sp.emotion = at::stack(emotion).to(device);
  if (enhanced) sp.enhancement = at::stack(enhancement).to(device);
  sp.shape = at::stack(shape).to(device);
  sp.lengths = at::tensor(lengths, at::kLong);
  const diffusion::GeneratedMotion out = generator_->Sample(sp, sampler, options);
  const FlameMotion m = ToFlame(out.face, out.head);
  const at::Tensor exp = m.exp.cpu(), jaw = m.jaw.cpu(), neck = m.neck.cpu();
  std::vector<flame::FlameSequence> result(batch.size());
  for (size_t b = 0; b < batch.size(); ++b) {
    const int64_t t = lengths[b];
    const auto i = static_cast<int64_t>(b);
    flame::FlameSequence& s = result[b];
    s.exp = exp[i].narrow(0, 0, t).contiguous();
    s.jaw = jaw[i].narrow(0, 0, t).contiguous();
    s.neck = neck[i].narrow(0, 0, t).contiguous();
    s.shape = batch[b].shape.cpu();
    s.fps = config_.features.fps;
  }
  return result;
}

}  // namespace ethead::model
