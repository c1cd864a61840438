#include "ethead/pipeline/talking_head.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <numeric>

#include "ethead/audio/decode.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/tensor_checks.h"
#include "ethead/pipeline/streaming.h"
#include "talking_head_impl.h"

namespace ethead::pipeline {

void StreamOptions::Validate() const {
  ETHEAD_CHECK(std::isfinite(context_ms) && context_ms >= 40 && context_ms <= 3600e3,
               "context_ms: ", context_ms,
               " is outside [40, 3600000] (a log-Mel frame reaches 40 ms before its motion frame)");
  ETHEAD_CHECK(std::isfinite(lookahead_ms) && lookahead_ms >= 0 && lookahead_ms <= 3600e3,
               "lookahead_ms: ", lookahead_ms, " is outside [0, 3600000]");
}

void InferenceOptions::Validate() const {
  ParseDevice(device);
  sampler.Validate();
  ETHEAD_CHECK(batch >= 1, "batch: must be >= 1, got ", batch);
}

at::Tensor ShapeBesideAudio(const std::string& audio_path) {
  std::filesystem::path p = audio_path;
  p.replace_extension(".npz");
  if (!std::filesystem::exists(p)) return {};
  at::Tensor shape;
  try {
    const io::TensorMap m = io::ReadNpz(p.string());
    auto it = m.find("shape");
    if (it != m.end() && it->second.numel() == flame::kNumShape) shape = it->second;
  } catch (const Error& e) {
    spdlog::warn("'{}': not used for the shape: {}", p.string(), e.what());
  }
  // A readable shape with a NaN is the subject's shape gone bad, not a
  // different file: an error, never a sequence of NaN.
  io::CheckFinite(shape, "'" + p.string() + "': member 'shape'");
  return shape;
}

at::Tensor ReadShape(const std::string& npz) {
  const io::TensorMap m = io::ReadNpz(npz);
  auto it = m.find("shape");
  ETHEAD_CHECK(it != m.end(), "'", npz, "': no member 'shape' (a FLAME sequence .npz)");
  ETHEAD_CHECK(it->second.numel() == flame::kNumShape, "'", npz, "': member 'shape' has ",
               it->second.numel(), " values, expected ", flame::kNumShape);
  io::CheckFinite(it->second, "'" + npz + "': member 'shape'");
  return it->second.to(at::kFloat).reshape({-1});
}

const flame::FlameModel& TalkingHead::Impl::Flame() {
  std::call_once(flame_once, [this] {
    flame_cpu = model->config().flame.LoadModel();
    if (options.vertices) flame_dev = flame_cpu.To(device);
  });
  return flame_cpu;
}

diffusion::SampleOptions TalkingHead::Impl::SampleOptions(uint64_t seed) const {
  diffusion::SampleOptions so;
  static_cast<diffusion::ExecutionOptions&>(so) = options.execution;
  so.bf16 = options.execution.bf16 && device.is_cuda();  // the CPU stays fp32
  so.seed = seed;
  return so;
}

TalkingHead::TalkingHead(const std::string& checkpoint, InferenceOptions options)
    : impl_(std::make_unique<Impl>()) {
  options.Validate();
  impl_->options = options;
  impl_->device = ParseDevice(options.device);
  impl_->checkpoint = io::ResolveCheckpoint(checkpoint);
  impl_->model = std::make_unique<model::TalkingHeadModel>(
      model::TalkingHeadModel::Load(impl_->checkpoint, impl_->device));
  const int64_t window = impl_->model->config().window;
  ETHEAD_CHECK(options.sampler.border_blend <= window, "border_blend (--border-blend) ",
               options.sampler.border_blend, " exceeds the checkpoint's window of ", window,
               " frames");
  impl_->featurizer = impl_->model->MakeFeaturizer(options.device);
  impl_->stats_cpu = impl_->model->stats().To(c10::Device(c10::kCPU));
  if (options.vertices) impl_->Flame();  // a missing FLAME model fails here, not mid-run
}

TalkingHead::~TalkingHead() = default;

const model::TalkingHeadConfig& TalkingHead::config() const { return impl_->model->config(); }
const InferenceOptions& TalkingHead::options() const { return impl_->options; }
const std::string& TalkingHead::checkpoint() const { return impl_->checkpoint; }
const flame::FlameModel& TalkingHead::flame_model() const { return impl_->Flame(); }

std::unique_ptr<SpeechStream> TalkingHead::OpenStream(const at::Tensor& shape) {
  return std::unique_ptr<SpeechStream>(new SpeechStream(*impl_, shape));
}

InferenceResult TalkingHead::Generate(const float* samples, int64_t n, double sample_rate,
                                      const at::Tensor& shape) {
  ETHEAD_CHECK(sample_rate > 0, "sample rate must be positive, got ", sample_rate);
  Utterance u;
  u.samples.assign(samples, samples + n);
  if (sample_rate != audio::kSpeechRate)
    u.samples = audio::Resample(u.samples, sample_rate, audio::kSpeechRate);
  u.shape = shape;
  return std::move(GenerateBatch({std::move(u)}).front());
}

InferenceResult TalkingHead::GenerateFile(const std::string& path, const at::Tensor& shape) {
  Utterance u;
  u.samples = model::LoadUtterance(path);
  u.shape = shape;
  return WithContext("'" + path + "'",
                     [&] { return std::move(GenerateBatch({std::move(u)}).front()); });
}

std::vector<InferenceResult> TalkingHead::GenerateBatch(const std::vector<Utterance>& utts) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  c10::InferenceMode guard;
  auto& model = *impl_->model;
  const auto& opt = impl_->options;
  std::vector<InferenceResult> results(utts.size());
  const model::MotionStats& stats = impl_->stats_cpu;
  // Features once per utterance (on the CPU), longest first.
  std::vector<model::UtteranceInputs> inputs(utts.size());
  for (size_t i = 0; i < utts.size(); ++i) {
    const auto& u = utts[i];
    WithContext("utterance " + std::to_string(i), [&] {
      const auto n = static_cast<int64_t>(u.samples.size());
      model::CheckUtterance(u.samples.data(), n, "audio");
      ETHEAD_CHECK(!u.shape.defined() || u.shape.numel() == flame::kNumShape, "shape has ",
                   u.shape.numel(), " values, expected ", flame::kNumShape);
      const model::SpeechFeatureFrames f = impl_->featurizer->Compute(u.samples.data(), n);
      inputs[i].content = stats.NormaliseContent(f.content);
      inputs[i].emotion = stats.NormaliseEmotion(f.emotion);
      if (f.enhancement.defined())
        inputs[i].enhancement = stats.NormaliseEnhancement(f.enhancement);
      inputs[i].shape =
          u.shape.defined() ? u.shape.to(at::kFloat).reshape({-1}) : at::zeros({flame::kNumShape});
    });
  }
  std::vector<size_t> order(utts.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return inputs[a].content.size(0) > inputs[b].content.size(0);
  });
  for (size_t i0 = 0; i0 < order.size(); i0 += opt.batch) {
    const size_t i1 = std::min(order.size(), i0 + static_cast<size_t>(opt.batch));
    std::vector<model::UtteranceInputs> batch;
    diffusion::SampleOptions so = impl_->SampleOptions(opt.seed + order[i0]);
    for (size_t k = i0; k < i1; ++k) {
      batch.push_back(inputs[order[k]]);
      so.row_seeds.push_back(opt.seed + order[k]);
    }
    std::vector<flame::FlameSequence> seqs = model.SampleSequences(batch, opt.sampler, so);
    for (size_t k = i0; k < i1; ++k) {
      InferenceResult& r = results[order[k]];
      r.sequence = std::move(seqs[k - i0]);
      // Checked before anything is written or reported (a NaN weight, an
      // overflow): one synchronisation per utterance.
      const std::string what = "utterance " + std::to_string(order[k]) + ": generated ";
      io::CheckFinite(r.sequence.exp, what + "'exp'");
      io::CheckFinite(r.sequence.jaw, what + "'jaw'");
      io::CheckFinite(r.sequence.neck, what + "'neck'");
      if (opt.vertices)
        r.vertices = flame::SkinFrames(impl_->flame_dev, r.sequence.exp, r.sequence.jaw,
                                       r.sequence.neck, r.sequence.shape)
                         .vertices;
    }
  }
  return results;
}

}  // namespace ethead::pipeline
