#include "ethead/pipeline/talking_head.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <mutex>
#include <numeric>

#include "ethead/audio/decode.h"
#include "ethead/backbones/embed.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/data/speech_features.h"
#include "ethead/train/trainer.h"

namespace ethead::pipeline {

void InferenceOptions::Validate() const {
  ParseDevice(device);
  sampler.Validate();
  ETHEAD_CHECK(precision == "fp32" || precision == "bf16",
               "precision: \"fp32\" or \"bf16\", got \"", precision, "\"");
  ETHEAD_CHECK(batch >= 1, "batch: must be >= 1, got ", batch);
}

struct TalkingHead::Impl {
  InferenceOptions options;
  std::string checkpoint;
  c10::Device device{c10::kCPU};
  std::unique_ptr<train::TalkingHeadModel> model;
  std::unique_ptr<data::SpeechFeaturizer> featurizer;
  flame::FlameModel flame_cpu, flame_dev;
  std::mutex mu;
};

TalkingHead::TalkingHead(const std::string& checkpoint, InferenceOptions options)
    : impl_(std::make_unique<Impl>()) {
  options.Validate();
  impl_->options = options;
  impl_->device = ParseDevice(options.device);
  impl_->checkpoint = train::ResolveCheckpoint(checkpoint);
  impl_->model = std::make_unique<train::TalkingHeadModel>(
      train::TalkingHeadModel::Load(impl_->checkpoint, impl_->device));
  const auto& cfg = impl_->model->config();
  impl_->featurizer = std::make_unique<data::SpeechFeaturizer>(cfg.features, options.device);
  // A fine-tuned run's backbones replace the published weights.
  const auto& tuned = impl_->model->backbone_tensors();
  const std::string origin = impl_->checkpoint + "/model.safetensors";
  auto has = [&](const char* prefix) {
    auto it = tuned.lower_bound(prefix);
    return it != tuned.end() && it->first.rfind(prefix, 0) == 0;
  };
  if (auto* e = impl_->featurizer->content_backbone(); e && has(train::kContentBackbonePrefix))
    e->LoadState(tuned, train::kContentBackbonePrefix, origin);
  if (auto* e = impl_->featurizer->emotion_backbone(); e && has(train::kEmotionBackbonePrefix))
    e->LoadState(tuned, train::kEmotionBackbonePrefix, origin);
  ETHEAD_CHECK(impl_->featurizer->content_dim() == cfg.face.content_dim &&
                   impl_->featurizer->emotion_dim() == cfg.face.emotion_dim,
               "checkpoint '", impl_->checkpoint, "': its features are ", cfg.face.content_dim,
               " + ", cfg.face.emotion_dim, " wide, the configured sources give ",
               impl_->featurizer->content_dim(), " + ", impl_->featurizer->emotion_dim());
  impl_->flame_cpu = cfg.flame.LoadModel();
  if (options.vertices) impl_->flame_dev = impl_->flame_cpu.To(impl_->device);
}

TalkingHead::~TalkingHead() = default;

const train::TalkingHeadConfig& TalkingHead::config() const { return impl_->model->config(); }
const InferenceOptions& TalkingHead::options() const { return impl_->options; }
const std::string& TalkingHead::checkpoint() const { return impl_->checkpoint; }
const flame::FlameModel& TalkingHead::flame_model() const { return impl_->flame_cpu; }

InferenceResult TalkingHead::Generate(const float* samples, int64_t n, double sample_rate,
                                      const at::Tensor& shape) {
  ETHEAD_CHECK(sample_rate > 0, "sample rate must be positive, got ", sample_rate);
  Utterance u;
  u.samples.assign(samples, samples + n);
  if (sample_rate != 16000.0) u.samples = audio::Resample(u.samples, sample_rate, 16000.0);
  audio::CheckSignal(u.samples.data(), static_cast<int64_t>(u.samples.size()), "audio");
  u.shape = shape;
  return std::move(GenerateBatch({std::move(u)}).front());
}

InferenceResult TalkingHead::GenerateFile(const std::string& path, const at::Tensor& shape) {
  Utterance u;
  u.samples = audio::LoadAudio(path, 16000);
  u.shape = shape;
  return WithContext("'" + path + "'",
                     [&] { return std::move(GenerateBatch({std::move(u)}).front()); });
}

std::vector<InferenceResult> TalkingHead::GenerateBatch(const std::vector<Utterance>& utts) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  c10::InferenceMode guard;
  auto& model = *impl_->model;
  const auto& opt = impl_->options;
  const c10::Device dev = impl_->device;
  std::vector<InferenceResult> results(utts.size());
  const data::MotionStats stats = model.stats().To(c10::Device(c10::kCPU));
  // Features once per utterance (on the CPU), longest first.
  std::vector<data::SpeechFeatureFrames> feats(utts.size());
  for (size_t i = 0; i < utts.size(); ++i) {
    const auto& u = utts[i];
    WithContext("utterance " + std::to_string(i), [&] {
      ETHEAD_CHECK(u.samples.size() >= 400, "too short: ", u.samples.size(),
                   " samples at 16 kHz (at least 25 ms needed)");
      ETHEAD_CHECK(!u.shape.defined() || u.shape.numel() == flame::kNumShape, "shape has ",
                   u.shape.numel(), " values, expected ", flame::kNumShape);
      feats[i] =
          impl_->featurizer->Compute(u.samples.data(), static_cast<int64_t>(u.samples.size()));
      feats[i].content = stats.NormaliseContent(feats[i].content);
      feats[i].emotion = stats.NormaliseEmotion(feats[i].emotion);
    });
  }
  std::vector<size_t> order(utts.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return feats[a].content.size(0) > feats[b].content.size(0);
  });
  const bool bf16 = opt.precision == "bf16" && dev.is_cuda();
  for (size_t i0 = 0; i0 < order.size(); i0 += opt.batch) {
    const size_t i1 = std::min(order.size(), i0 + static_cast<size_t>(opt.batch));
    const int64_t n = feats[order[i0]].content.size(0);
    std::vector<at::Tensor> content, emotion, shape;
    std::vector<int64_t> lengths;
    std::vector<uint64_t> seeds;
    for (size_t k = i0; k < i1; ++k) {
      const size_t i = order[k];
      const int64_t t = feats[i].content.size(0);
      auto pad = [&](const at::Tensor& x) {
        return t == n ? x : at::cat({x, x.narrow(0, t - 1, 1).expand({n - t, x.size(1)})});
      };
      content.push_back(pad(feats[i].content));
      emotion.push_back(pad(feats[i].emotion));
      shape.push_back(utts[i].shape.defined() ? utts[i].shape.to(at::kFloat).reshape({-1})
                                              : at::zeros({flame::kNumShape}));
      lengths.push_back(t);
      seeds.push_back(opt.seed + i);
    }
    diffusion::SpeechFeatures sp;
    sp.content = at::stack(content).to(dev);
    sp.emotion = at::stack(emotion).to(dev);
    sp.shape = at::stack(shape).to(dev);
    sp.lengths = at::tensor(lengths, at::kLong);
    diffusion::GeneratedMotion out;
    {
      diffusion::SampleOptions so;
      so.seed = opt.seed + order[i0];
      so.row_seeds = seeds;
      so.cuda_graphs = opt.cuda_graphs;
      so.host_noise = opt.host_noise;
      so.bf16 = bf16;
      out = model.generator()->Sample(sp, opt.sampler, so);
    }
    const train::FlameMotion m = model.ToFlame(out.face.to(at::kFloat), out.head.to(at::kFloat));
    const at::Tensor exp = m.exp.cpu(), jaw = m.jaw.cpu(), neck = m.neck.cpu();
    for (size_t k = i0; k < i1; ++k) {
      const size_t i = order[k];
      const int64_t b = static_cast<int64_t>(k - i0), t = lengths[b];
      InferenceResult& r = results[i];
      r.sequence.exp = exp[b].narrow(0, 0, t).contiguous();
      r.sequence.jaw = jaw[b].narrow(0, 0, t).contiguous();
      r.sequence.neck = neck[b].narrow(0, 0, t).contiguous();
      r.sequence.shape = shape[b];
      r.sequence.fps = model.config().features.fps;
      if (opt.vertices)
        r.vertices = flame::SkinFrames(impl_->flame_dev, r.sequence.exp, r.sequence.jaw,
                                       r.sequence.neck, r.sequence.shape)
                         .vertices;
    }
  }
  return results;
}

}  // namespace ethead::pipeline
