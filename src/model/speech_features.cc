#include "ethead/model/speech_features.h"

#include <ATen/ATen.h>

#include <cmath>
#include <mutex>
#include <optional>

#include "ethead/audio/decode.h"
#include "ethead/audio/features.h"
#include "ethead/audio/media.h"
#include "ethead/backbones/align.h"
#include "ethead/backbones/embed.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/mase/speech_encoder.h"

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
  std::vector<float> samples = audio::LoadSpeechFile(path, audio::kSpeechRate);
  CheckUtterance(samples.data(), static_cast<int64_t>(samples.size()), "'" + path + "'");
  return samples;
}

void SpeechFeatureConfig::Validate() const {
  ETHEAD_CHECK(content == "wavlm" || content == "mel",
               "content: expected \"wavlm\" or \"mel\", got \"", content, "\"");
  ETHEAD_CHECK(
      emotion == "emotion2vec" || emotion == "prosody" || emotion == "mase" || emotion == "none",
      "emotion: expected \"emotion2vec\", \"prosody\", \"mase\" or \"none\", got \"", emotion,
      "\"");
  ETHEAD_CHECK(enhancement == "none" || enhancement == "mase" || enhancement == "f0",
               "enhancement: expected \"none\", \"mase\" or \"f0\", got \"", enhancement, "\"");
  ETHEAD_CHECK(enhancement == "none" || emotion != "none", "enhancement: \"", enhancement,
               "\" modulates the emotion features, but emotion is \"none\"");
  ETHEAD_CHECK((emotion != "mase" && enhancement != "mase") || uses_mase(),
               "mase_encoder: emotion or enhancement \"mase\" needs a MASE export folder "
               "(ethead export-encoder)");
  ETHEAD_CHECK(content != "wavlm" || !wavlm_weights.empty(),
               "wavlm_weights: content \"wavlm\" needs the converted WavLM weights "
               "(scripts/convert_weights.py), or content \"mel\"");
  ETHEAD_CHECK(emotion != "emotion2vec" || !emotion2vec_weights.empty(),
               "emotion2vec_weights: emotion \"emotion2vec\" needs the converted emotion2vec "
               "weights (scripts/convert_weights.py), or emotion \"prosody\"");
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
  std::shared_ptr<const mase::SpeechEncoder> mase;
  int64_t content_dim = 0, emotion_dim = 0, enhancement_dim = 0;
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

  // The normalised F0 of each motion frame: log2 F0 of its voiced front-end
  // frames averaged, standardised over the utterance's voiced frames; 0 where
  // a frame has no voiced front-end frame (or the utterance none). (T, 1)
  at::Tensor NormalisedF0(const audio::Features& f, int64_t frames) const {
    const int64_t rows = f.mel.rows;
    std::vector<double> lf(frames, 0.0);
    std::vector<bool> voiced(frames, false);
    double n = 0, s = 0, ss = 0;
    for (int64_t t = 0; t < frames; ++t) {
      double sum = 0, cnt = 0;
      for (int64_t k = 0; k < stack; ++k) {
        const int64_t r = MelRow(t, k, config.fps, f.frame_rate, rows);
        if (f.f0[r] > 0) sum += std::log2(f.f0[r] / 100.0), cnt += 1;
      }
      if (cnt > 0) {
        lf[t] = sum / cnt;
        voiced[t] = true;
        n += 1, s += lf[t], ss += lf[t] * lf[t];
      }
    }
    const double mean = n > 0 ? s / n : 0.0;
    const double sd = n > 0 ? std::sqrt(std::max(ss / n - mean * mean, 0.0)) : 0.0;
    at::Tensor out = at::zeros({frames, kF0EnhancementDim}, at::kFloat);
    float* o = out.data_ptr<float>();
    for (int64_t t = 0; t < frames; ++t)
      if (voiced[t]) o[t] = static_cast<float>((lf[t] - mean) / std::max(sd, 1e-3));
    return out;
  }

  at::Tensor Mase(const float* signal, int64_t n, int64_t frames) const {
    std::lock_guard<std::mutex> lock(backbone_mu);
    at::Tensor m = mase->Encode(std::vector<float>(signal, signal + n));
    ETHEAD_CHECK(m.dim() == 2 && m.size(0) == frames, "speech features: the MASE encoder gave ",
                 m.sizes(), " for ", frames, " frames");
    // A normal tensor (Encode runs under InferenceMode): the trainer's
    // autograd may save it.
    return m.to(at::kFloat).clone();
  }

  at::Tensor Backbone(const backbones::Embedder& e, const float* signal, int64_t n) const {
    std::lock_guard<std::mutex> lock(backbone_mu);
    io::TensorMap m = e.Embed(signal, n);
    return m.at("features").to(at::kCPU, at::kFloat).contiguous();
  }
};

SpeechFeaturizer::SpeechFeaturizer(const SpeechFeatureConfig& config, const std::string& device,
                                   std::shared_ptr<const mase::SpeechEncoder> encoder)
    : impl_(std::make_unique<Impl>()) {
  config.Validate();
  impl_->config = config;
  impl_->stack = config.mel_stack();
  if (config.content == "mel" || config.emotion == "prosody" || config.enhancement == "f0")
    impl_->front_end.emplace(config.front_end);
  SpeechFeatureConfig& c = impl_->config;
  if (encoder) {
    impl_->mase = std::move(encoder);
    c.mase_model = impl_->mase->config();
  } else if (!config.mase_encoder.empty()) {
    const std::string fp = mase::EncoderFingerprint(config.mase_encoder);
    ETHEAD_CHECK(config.mase_fingerprint.empty() || config.mase_fingerprint == fp,
                 "mase_encoder: '", config.mase_encoder, "/model.safetensors' is ", fp,
                 ", the run was made with the encoder ", config.mase_fingerprint);
    impl_->mase = std::make_shared<const mase::SpeechEncoder>(
        mase::SpeechEncoder::Load(config.mase_encoder, ParseDevice(device)));
    c.mase_fingerprint = fp;
    c.mase_model = impl_->mase->config();
  } else {
    ETHEAD_CHECK(!config.mase_model.has_value(), "mase_model: set, but no mase_encoder folder ",
                 "and no checkpoint encoder to load it from");
  }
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
  const int64_t mase_dim = impl_->mase ? impl_->mase->dim() : 0;
  if (config.emotion == "mase")
    impl_->emotion_dim = mase_dim;
  else if (config.emotion == "none")
    impl_->emotion_dim = 0;
  else
    impl_->emotion_dim =
        impl_->e2v ? impl_->Backbone(*impl_->e2v, probe.data(), n).size(-1) : kProsodyDim;
  impl_->enhancement_dim = config.enhancement == "mase" ? mase_dim
                           : config.enhancement == "f0" ? kF0EnhancementDim
                                                        : 0;
}

SpeechFeaturizer::~SpeechFeaturizer() = default;

int64_t SpeechFeaturizer::content_dim() const { return impl_->content_dim; }
int64_t SpeechFeaturizer::emotion_dim() const { return impl_->emotion_dim; }
int64_t SpeechFeaturizer::enhancement_dim() const { return impl_->enhancement_dim; }
int64_t SpeechFeaturizer::mase_dim() const { return impl_->mase ? impl_->mase->dim() : 0; }
std::shared_ptr<const mase::SpeechEncoder> SpeechFeaturizer::mase_encoder() const {
  return impl_->mase;
}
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
  const std::string& emo = impl_->config.emotion;
  if (impl_->mase) out.mase = impl_->Mase(signal, n, frames);
  if (emo == "mase")
    out.emotion = out.mase;
  else if (emo == "none")
    out.emotion = at::zeros({frames, 0}, at::kFloat);
  else
    out.emotion = impl_->e2v ? impl_->Backbone(*impl_->e2v, signal, n) : impl_->Prosody(*f, frames);
  if (out.content.dim() == 3) out.content = out.content.squeeze(0);
  if (out.emotion.dim() == 3) out.emotion = out.emotion.squeeze(0);
  if (impl_->config.enhancement == "mase") out.enhancement = out.mase;
  if (impl_->config.enhancement == "f0") out.enhancement = impl_->NormalisedF0(*f, frames);
  ETHEAD_CHECK(out.content.size(0) == frames && out.emotion.size(0) == frames,
               "speech features: expected ", frames, " frames, got ", out.content.size(0), " and ",
               out.emotion.size(0));
  return out;
}

}  // namespace ethead::model
