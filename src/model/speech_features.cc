#include "ethead/model/speech_features.h"

#include <ATen/ATen.h>

#include <cmath>
#include <mutex>
#include <optional>

#include "ethead/audio/decode.h"
#include "ethead/audio/features.h"
#include "ethead/backbones/align.h"
#include "ethead/backbones/embed.h"
#include "ethead/core/error.h"

namespace ethead::model {
namespace {

constexpr int64_t kCoarseBands = 8;

// Index of the 10 ms frame that motion frame `t` at `fps` maps to, plus `k`,
// clamped into [0, rows).
int64_t MelRow(int64_t t, int64_t k, double fps, double mel_rate, int64_t rows) {
  const auto centre = static_cast<int64_t>(std::llround(t * mel_rate / fps));
  return std::clamp<int64_t>(centre - 1 + k, 0, rows - 1);
}

}  // namespace

void CheckUtterance(const float* signal, int64_t n, const std::string& origin) {
  audio::CheckSignal(signal, n, origin);
  ETHEAD_CHECK(n >= kMinSamples, origin, ": too short (", n, " samples at 16 kHz; the speech ",
               "backbones' receptive field of ", kMinSamples, " samples (25 ms) is the least)");
}

std::vector<float> LoadUtterance(const std::string& path) {
  std::vector<float> samples = audio::LoadAudio(path, audio::kSpeechRate);
  CheckUtterance(samples.data(), static_cast<int64_t>(samples.size()), "'" + path + "'");
  return samples;
}

void SpeechFeatureConfig::Validate() const {
  ETHEAD_CHECK(content == "wavlm" || content == "mel",
               "content: expected \"wavlm\" or \"mel\", got \"", content, "\"");
  ETHEAD_CHECK(emotion == "emotion2vec" || emotion == "prosody",
               "emotion: expected \"emotion2vec\" or \"prosody\", got \"", emotion, "\"");
  ETHEAD_CHECK(content != "wavlm" || !wavlm_weights.empty(),
               "wavlm_weights: content \"wavlm\" needs the converted WavLM weights "
               "(tools/convert_weights.py), or content \"mel\"");
  ETHEAD_CHECK(emotion != "emotion2vec" || !emotion2vec_weights.empty(),
               "emotion2vec_weights: emotion \"emotion2vec\" needs the converted emotion2vec "
               "weights (tools/convert_weights.py), or emotion \"prosody\"");
  ETHEAD_CHECK(fps > 0, "fps: must be positive, got ", fps);
  front_end.Validate();
  ETHEAD_CHECK(front_end.mel.sample_rate == audio::kSpeechRate,
               "front_end.mel.sample_rate: ", "the models take ", audio::kSpeechRate,
               " Hz audio, got ", front_end.mel.sample_rate);
  ETHEAD_CHECK(mel_stack() >= 1, "front_end.mel.hop_length: ", front_end.mel.hop_length,
               " samples at ", front_end.mel.sample_rate, " Hz give fewer than one front-end ",
               "frame per motion frame at fps ", fps);
}

int64_t SpeechFeatureConfig::mel_stack() const {
  // The nearest whole number of front-end frames: exactly 4 at the defaults.
  return std::llround(front_end.mel.sample_rate / (front_end.mel.hop_length * fps));
}

int64_t MelContentDim(const SpeechFeatureConfig& config) {
  return config.mel_stack() * config.front_end.mel.n_mels;
}

struct SpeechFeaturizer::Impl {
  SpeechFeatureConfig config;
  int64_t stack = 0;  // config.mel_stack()
  std::optional<audio::FeatureExtractor> front_end;
  std::unique_ptr<backbones::Embedder> wavlm, e2v;
  int64_t content_dim = 0, emotion_dim = 0;
  mutable std::mutex backbone_mu;

  at::Tensor MelContent(const audio::Features& f, int64_t frames) const {
    const int64_t rows = f.mel.rows, bands = f.mel.cols;
    at::Tensor out = at::empty({frames, stack * bands}, at::kFloat);
    float* o = out.data_ptr<float>();
    for (int64_t t = 0; t < frames; ++t)
      for (int64_t k = 0; k < stack; ++k) {
        const float* row = &f.mel.data[MelRow(t, k, config.fps, f.frame_rate, rows) * bands];
        std::copy(row, row + bands, o + (t * stack + k) * bands);
      }
    return out;
  }

  at::Tensor Prosody(const audio::Features& f, int64_t frames) const {
    const int64_t rows = f.mel.rows, bands = f.mel.cols;
    std::vector<double> logf0(frames), voicing(frames), saliency(frames), energy(frames);
    std::vector<double> coarse(frames * kCoarseBands);
    for (int64_t t = 0; t < frames; ++t) {
      double lf = 0, voiced = 0, v = 0, s = 0, e = 0;
      std::vector<double> cb(kCoarseBands, 0.0);
      for (int64_t k = 0; k < stack; ++k) {
        const int64_t r = MelRow(t, k, config.fps, f.frame_rate, rows);
        if (f.f0[r] > 0) {
          lf += std::log2(f.f0[r] / 100.0);
          voiced += 1;
        }
        v += f.voicing[r];
        s += f.saliency[r];
        for (int64_t b = 0; b < bands; ++b) {
          e += f.mel(r, b);
          cb[b * kCoarseBands / bands] += f.mel(r, b);
        }
      }
      logf0[t] = voiced > 0 ? lf / voiced : 0.0;
      voicing[t] = v / stack;
      saliency[t] = s / stack;
      energy[t] = e / (stack * bands);
      for (int64_t c = 0; c < kCoarseBands; ++c)
        coarse[t * kCoarseBands + c] = cb[c] / (stack * bands / kCoarseBands);
    }
    auto mean_std = [](const std::vector<double>& x, const std::vector<bool>* keep) {
      double n = 0, s = 0, ss = 0;
      for (size_t i = 0; i < x.size(); ++i)
        if (!keep || (*keep)[i]) n += 1, s += x[i], ss += x[i] * x[i];
      if (n == 0) return std::pair<double, double>(0.0, 0.0);
      const double m = s / n;
      return std::pair<double, double>(m, std::sqrt(std::max(ss / n - m * m, 0.0)));
    };
    std::vector<bool> voiced(frames);
    int64_t nv = 0;
    for (int64_t t = 0; t < frames; ++t) nv += (voiced[t] = voicing[t] > 0.5 && logf0[t] != 0.0);
    const auto [f0_mean, f0_std] = mean_std(logf0, &voiced);
    const auto [e_mean, e_std] = mean_std(energy, nullptr);
    const double s_mean = mean_std(saliency, nullptr).first;
    at::Tensor out = at::empty({frames, kProsodyDim}, at::kFloat);
    float* o = out.data_ptr<float>();
    // Log-Mel energies are around -5..5; scale them to unit-ish ranges.
    for (int64_t t = 0; t < frames; ++t) {
      float* p = o + t * kProsodyDim;
      const double delta = t > 0 ? energy[t] - energy[t - 1] : 0.0;
      int i = 0;
      p[i++] = static_cast<float>(logf0[t]);
      p[i++] = static_cast<float>(voicing[t]);
      p[i++] = static_cast<float>(saliency[t]);
      p[i++] = static_cast<float>(energy[t] / 5.0);
      p[i++] = static_cast<float>(delta / 5.0);
      for (int64_t c = 0; c < kCoarseBands; ++c)
        p[i++] = static_cast<float>(coarse[t * kCoarseBands + c] / 5.0);
      p[i++] = static_cast<float>(f0_mean);
      p[i++] = static_cast<float>(f0_std);
      p[i++] = static_cast<float>(e_mean / 5.0);
      p[i++] = static_cast<float>(e_std / 5.0);
      p[i++] = static_cast<float>(static_cast<double>(nv) / frames);
      p[i++] = static_cast<float>(s_mean);
    }
    return out;
  }

  at::Tensor Backbone(const backbones::Embedder& e, const float* signal, int64_t n) const {
    std::lock_guard<std::mutex> lock(backbone_mu);
    io::TensorMap m = e.Embed(signal, n);
    return m.at("features").to(at::kCPU, at::kFloat).contiguous();
  }
};

SpeechFeaturizer::SpeechFeaturizer(const SpeechFeatureConfig& config, const std::string& device)
    : impl_(std::make_unique<Impl>()) {
  config.Validate();
  impl_->config = config;
  impl_->stack = config.mel_stack();
  if (config.content == "mel" || config.emotion == "prosody")
    impl_->front_end.emplace(config.front_end);
  auto load = [&](const std::string& model, const std::string& weights, const std::string& layer) {
    backbones::EmbedOptions o;
    o.model = model;
    o.weights = weights;
    o.layer = layer;
    o.fps = config.fps;
    o.device = device;
    return std::make_unique<backbones::Embedder>(o);
  };
  if (config.content == "wavlm")
    impl_->wavlm = load("wavlm", config.wavlm_weights, config.wavlm_layer);
  if (config.emotion == "emotion2vec")
    impl_->e2v = load("emotion2vec", config.emotion2vec_weights, config.emotion2vec_layer);
  // Widths: the parameter-free sources are fixed; a backbone's is read off
  // one second of silence.
  const std::vector<float> probe(audio::kSpeechRate, 0.0f);
  const auto n = static_cast<int64_t>(probe.size());
  impl_->content_dim = impl_->wavlm ? impl_->Backbone(*impl_->wavlm, probe.data(), n).size(-1)
                                    : MelContentDim(config);
  impl_->emotion_dim =
      impl_->e2v ? impl_->Backbone(*impl_->e2v, probe.data(), n).size(-1) : kProsodyDim;
}

SpeechFeaturizer::~SpeechFeaturizer() = default;

int64_t SpeechFeaturizer::content_dim() const { return impl_->content_dim; }
int64_t SpeechFeaturizer::emotion_dim() const { return impl_->emotion_dim; }
const SpeechFeatureConfig& SpeechFeaturizer::config() const { return impl_->config; }
backbones::Embedder* SpeechFeaturizer::content_backbone() const { return impl_->wavlm.get(); }
backbones::Embedder* SpeechFeaturizer::emotion_backbone() const { return impl_->e2v.get(); }

SpeechFeatureFrames SpeechFeaturizer::Compute(const float* signal, int64_t n) const {
  CheckUtterance(signal, n, "speech features");
  const int64_t frames = backbones::MotionFrames(n, audio::kSpeechRate, impl_->config.fps);
  ETHEAD_CHECK(frames >= 1, "speech features: clip too short for one motion frame");
  std::optional<audio::Features> f;
  if (impl_->front_end) f = impl_->front_end->Compute(std::vector<float>(signal, signal + n));
  SpeechFeatureFrames out;
  out.content =
      impl_->wavlm ? impl_->Backbone(*impl_->wavlm, signal, n) : impl_->MelContent(*f, frames);
  out.emotion = impl_->e2v ? impl_->Backbone(*impl_->e2v, signal, n) : impl_->Prosody(*f, frames);
  if (out.content.dim() == 3) out.content = out.content.squeeze(0);
  if (out.emotion.dim() == 3) out.emotion = out.emotion.squeeze(0);
  ETHEAD_CHECK(out.content.size(0) == frames && out.emotion.size(0) == frames,
               "speech features: expected ", frames, " frames, got ", out.content.size(0), " and ",
               out.emotion.size(0));
  return out;
}

}  // namespace ethead::model
