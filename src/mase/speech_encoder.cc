#include "ethead/mase/speech_encoder.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/core/sha256.h"
#include "ethead/io/file_util.h"
#include "ethead/io/safetensors.h"
#include "ethead/io/state_dict.h"
#include "ethead/mase/self_distillation.h"

namespace ethead::mase {
namespace fs = std::filesystem;
namespace {
constexpr int64_t kWindowsPerCall = 16;
}  // namespace

SpeechEncoder::SpeechEncoder(const MaseConfig& config, c10::Device device)
    : config_(config), device_(device) {
  config_.Validate();
  audio_ = AudioBranch(config_);
  fusion_ = Fusion(config_);
  audio_->to(device_);
  fusion_->to(device_);
  audio_->eval();
  fusion_->eval();
  mel_ = std::make_shared<audio::MelSpectrogram>(config_.audio.mel);
}

io::TensorMap SpeechEncoder::State() const {
  io::NamedTensors t = io::ModuleTensors(*audio_, "audio.");
  for (auto& p : io::ModuleTensors(*fusion_, "fusion.")) t.push_back(std::move(p));
  return io::StateOf(t);
}

void SpeechEncoder::LoadState(const io::TensorMap& state, const std::string& source) {
  io::LoadState(io::Targets(State()), state, source);
}

std::string EncoderFingerprint(const std::string& dir) {
  const std::string weights = (fs::path(dir) / "model.safetensors").string();
  const std::string config = (fs::path(dir) / "config.json").string();
  ETHEAD_CHECK(fs::is_regular_file(weights), "speech encoder '", dir, "': no file '", weights,
               "' (an `ethead export-encoder` folder)");
  const MaseConfig c = LoadMaseModelConfig(config);
  return "sha256:" + Sha256File(weights) + ";width:" + std::to_string(c.width);
}

SpeechEncoder SpeechEncoder::Load(const std::string& dir, c10::Device device) {
  const MaseConfig config = LoadMaseModelConfig(dir + "/config.json");
  SpeechEncoder enc(config, device);
  const std::string weights = dir + "/model.safetensors";
  enc.LoadState(io::LoadSafeTensors(weights), weights);
  return enc;
}

void SpeechEncoder::Save(const std::string& dir) const {
  io::AtomicDirectory out(dir);
  io::SaveSafeTensors(out.Path("model.safetensors"), State(), {{"format", "pt"}});
  const Json j = {{"model", ToJson(config_)}};
  io::WriteFileAtomic(out.Path("config.json"), j.dump(2) + "\n");
  out.Commit();
}

at::Tensor SpeechEncoder::Encode(const std::vector<float>& samples) const {
  const auto& c = config_;
  const int64_t n = static_cast<int64_t>(samples.size());
  const int64_t pt = c.audio.patch_time, fp = c.FreqPatches(), per_frame = c.MelPerFrame();
  const int64_t m = audio::NumFrames(c.audio.mel, n);
  const double rate = c.audio.mel.sample_rate;
  ETHEAD_CHECK(m >= pt, "speech encoder: ", n, " samples (", n / rate, " s) give ", m,
               " log-Mel frames; one patch needs ", pt, " (",
               (pt - 1) * c.audio.mel.hop_length / rate, " s)");
  for (float v : samples) ETHEAD_CHECK(std::isfinite(v), "speech encoder: non-finite sample");
  const int64_t frames = std::llround(double(n) * kMotionFps / rate);  // round(N / 640)

  c10::InferenceMode guard;
  const audio::FeatureMatrix fm = mel_->Compute(samples);
  at::Tensor mel =
      at::from_blob(const_cast<float*>(fm.data.data()), {fm.rows, fm.cols}, at::kFloat).clone();
  const int64_t w = c.MelFrames(), tp = c.TimePatches();
  const int64_t mp = (m + pt - 1) / pt * pt;  // whole time patches
  const double silence = std::log(c.audio.mel.log_offset);
  const int64_t padded = std::max(mp, w);
  mel = at::cat({mel, at::full({padded - m, fm.cols}, silence, at::kFloat)}, 0);

  std::vector<int64_t> starts;
  at::Tensor padding;  // (1, audio tokens) for an utterance shorter than a window
  if (mp <= w) {
    starts.push_back(0);
    const int64_t valid = mp / pt;
    padding = (at::arange(tp).ge(valid)).repeat_interleave(fp).unsqueeze(0);
  } else {
    const int64_t hop = std::max<int64_t>(pt, w / 2 / pt * pt);
    for (int64_t s = 0; s + w < mp; s += hop) starts.push_back(s);
    starts.push_back(mp - w);
  }

  const int64_t out_frames = padded / per_frame, frames_per_window = w / per_frame;
  at::Tensor sum = at::zeros({out_frames, dim()}, at::kFloat);
  at::Tensor count = at::zeros({out_frames, 1}, at::kFloat);
  for (size_t i0 = 0; i0 < starts.size(); i0 += kWindowsPerCall) {
    const size_t i1 = std::min(starts.size(), i0 + kWindowsPerCall);
    std::vector<at::Tensor> windows;
    for (size_t i = i0; i < i1; ++i) windows.push_back(mel.narrow(0, starts[i], w));
    at::Tensor x = at::stack(windows).to(device_);
    at::Tensor pad = padding.defined() ? padding.to(device_) : at::Tensor();
    at::Tensor a = audio_.ptr()->forward(x, {}, pad);
    at::Tensor fusion_pad =
        pad.defined() ? at::cat({at::zeros({1, 1}, pad.options()), pad}, 1) : at::Tensor();
    at::Tensor z = fusion_.ptr()->forward(a, {}, {}, fusion_pad);
    at::Tensor tokens = z.narrow(1, 1, tp * fp).reshape({z.size(0), tp, fp, dim()}).mean(2);
    // Time patch centres -> frames: (W, D, T_p) -> (W, D, frames per window).
    at::Tensor f = at::upsample_linear1d(tokens.transpose(1, 2), {frames_per_window},
                                         /*align_corners=*/false)
                       .transpose(1, 2)
                       .to(at::kCPU, at::kFloat);
    for (size_t i = i0; i < i1; ++i) {
      const int64_t f0 = starts[i] / per_frame;
      sum.narrow(0, f0, frames_per_window).add_(f[static_cast<int64_t>(i - i0)]);
      count.narrow(0, f0, frames_per_window).add_(1.0);
    }
  }
  at::Tensor out = sum / count.clamp_min(1.0);
  const int64_t valid_frames = mp / per_frame;
  ETHEAD_CHECK(frames <= valid_frames, "speech encoder: ", frames, " frames for ", valid_frames,
               " covered");
  return out.narrow(0, 0, frames).clone();
}

at::Tensor SpeechEncoder::Pooled(const std::vector<float>& samples) const {
  return Encode(samples).mean(0);
}

SpeechEncoder ExtractSpeechEncoder(const SelfDistillationImpl& model) {
  const auto params = model.teacher->parameters();
  const c10::Device device = params.empty() ? c10::Device(c10::kCPU) : params.front().device();
  SpeechEncoder enc(model.config(), device);
  io::TensorMap teacher;
  for (const auto& [name, t] : model.State()) {
    for (const char* prefix : {"teacher.audio.", "teacher.fusion."})
      if (name.rfind(prefix, 0) == 0) teacher[name.substr(8)] = t;
  }
  enc.LoadState(teacher, "the teacher");
  return enc;
}

}  // namespace ethead::mase
