#include "ethead/mase/config.h"

#include <cmath>

#include "ethead/core/error.h"
#include "ethead/core/rates.h"

namespace ethead::mase {
namespace {

template <typename T>
[[noreturn]] void Bad(const char* key, const T& value, const std::string& expected) {
  ETHEAD_FAIL("mase config: ", key, " = ", value, ": expected ", expected);
}

void Positive(const char* key, int64_t v) {
  if (v < 1) Bad(key, v, ">= 1");
}

void Ratio(const char* key, double v) {
  if (!(v > 0 && v < 1)) Bad(key, v, "a ratio in (0, 1)");
}

void InUnit(const char* key, double v) {
  if (!(v >= 0 && v <= 1)) Bad(key, v, "a value in [0, 1]");
}

void PositiveReal(const char* key, double v) {
  if (!(v > 0) || !std::isfinite(v)) Bad(key, v, "a positive number");
}

}  // namespace

int64_t MaseConfig::MelPerFrame() const {
  const double per_frame = audio.mel.sample_rate / double(audio.mel.hop_length) / kMotionFps;
  return static_cast<int64_t>(std::llround(per_frame));
}
int64_t MaseConfig::MelFrames() const { return window_frames * MelPerFrame(); }
int64_t MaseConfig::TimePatches() const { return MelFrames() / audio.patch_time; }
int64_t MaseConfig::FreqPatches() const { return audio.mel.n_mels / audio.patch_freq; }
int64_t MaseConfig::AudioTokens() const { return TimePatches() * FreqPatches(); }
int64_t MaseConfig::VisualTimeSteps() const { return window_frames / visual.tubelet_frames; }
int64_t MaseConfig::VisualSide() const { return visual.image_size / visual.patch_size; }
int64_t MaseConfig::VisualTokens() const { return VisualTimeSteps() * VisualSide() * VisualSide(); }
int64_t MaseConfig::PlaceholderTokens() const {
  return fusion.placeholder_tokens ? *fusion.placeholder_tokens : VisualTimeSteps();
}
int64_t MaseConfig::AudioMasked() const {
  return static_cast<int64_t>(std::llround(masking.audio_mask_ratio * double(AudioTokens())));
}

void MaseConfig::Validate() const {
  audio.mel.Validate();
  Positive("window_frames", window_frames);
  Positive("width", width);
  PositiveReal("mlp_ratio", mlp_ratio);
  // The model's frame grid: a whole number of log-Mel frames per video frame.
  const double per_frame = audio.mel.sample_rate / double(audio.mel.hop_length) / kMotionFps;
  if (std::abs(per_frame - std::round(per_frame)) > 1e-9 || per_frame < 1)
    Bad("audio.mel.hop_length", audio.mel.hop_length,
        "a hop giving a whole number of log-Mel frames per 25 fps video frame (sample_rate / "
        "hop / 25 = " +
            std::to_string(per_frame) + ")");
  Positive("audio.patch_time", audio.patch_time);
  Positive("audio.patch_freq", audio.patch_freq);
  Positive("audio.depth", audio.depth);
  Positive("audio.heads", audio.heads);
  if (MelFrames() % audio.patch_time != 0)
    Bad("audio.patch_time", audio.patch_time,
        "a divisor of the window's " + std::to_string(MelFrames()) + " log-Mel frames (" +
            std::to_string(window_frames) + " video frames)");
  if (audio.mel.n_mels % audio.patch_freq != 0)
    Bad("audio.patch_freq", audio.patch_freq,
        "a divisor of audio.mel.n_mels = " + std::to_string(audio.mel.n_mels));
  if (audio.mel_mean.has_value() != audio.mel_std.has_value())
    Bad("audio.mel_std", audio.mel_std ? std::to_string(*audio.mel_std) : std::string("null"),
        "set together with audio.mel_mean (both null or both numbers)");
  if (audio.mel_mean && !std::isfinite(*audio.mel_mean))
    Bad("audio.mel_mean", *audio.mel_mean, "a finite number");
  if (audio.mel_std) PositiveReal("audio.mel_std", *audio.mel_std);
  if (width % audio.heads != 0)
    Bad("audio.heads", audio.heads, "a divisor of width = " + std::to_string(width));
  // Separable sin-cos positions: half the channels for time, half (audio) or
  // two quarters (visual rows, columns) for the rest, each sin + cos.
  if (width % 8 != 0) Bad("width", width, "a multiple of 8 (sin-cos positional embeddings)");

  if (visual_branch) {
    Positive("visual.image_size", visual.image_size);
    Positive("visual.tubelet_frames", visual.tubelet_frames);
    Positive("visual.patch_size", visual.patch_size);
    Positive("visual.depth", visual.depth);
    Positive("visual.heads", visual.heads);
    if (window_frames % visual.tubelet_frames != 0)
      Bad("visual.tubelet_frames", visual.tubelet_frames,
          "a divisor of window_frames = " + std::to_string(window_frames));
    if (visual.image_size % visual.patch_size != 0)
      Bad("visual.patch_size", visual.patch_size,
          "a divisor of visual.image_size = " + std::to_string(visual.image_size));
    if (width % visual.heads != 0)
      Bad("visual.heads", visual.heads, "a divisor of width = " + std::to_string(width));
  }
  Positive("fusion.depth", fusion.depth);
  Positive("fusion.heads", fusion.heads);
  if (width % fusion.heads != 0)
    Bad("fusion.heads", fusion.heads, "a divisor of width = " + std::to_string(width));
  if (fusion.placeholder_tokens) Positive("fusion.placeholder_tokens", *fusion.placeholder_tokens);

  Positive("head.out_dim", head.out_dim);
  Positive("head.hidden_dim", head.hidden_dim);
  Positive("head.bottleneck_dim", head.bottleneck_dim);
  Positive("head.layers", head.layers);

  if (masking.audio_masking != "emotion" && masking.audio_masking != "uniform")
    Bad("masking.audio_masking", masking.audio_masking, "\"emotion\" or \"uniform\"");
  if (masking.visual_masking != "emotion" && masking.visual_masking != "random")
    Bad("masking.visual_masking", masking.visual_masking, "\"emotion\" or \"random\"");
  Ratio("masking.audio_mask_ratio", masking.audio_mask_ratio);
  if (AudioMasked() < 1 || AudioMasked() >= AudioTokens())
    Bad("masking.audio_mask_ratio", masking.audio_mask_ratio,
        "a ratio that masks at least one and not all of the " + std::to_string(AudioTokens()) +
            " audio patches");
  PositiveReal("masking.saliency_temperature", masking.saliency_temperature);
  InUnit("masking.uniform_weight", masking.uniform_weight);
  Ratio("masking.visual_ratio_start", masking.visual_ratio_start);
  Ratio("masking.visual_ratio_end", masking.visual_ratio_end);
  if (!(masking.candidate_factor >= 1) || !std::isfinite(masking.candidate_factor))
    Bad("masking.candidate_factor", masking.candidate_factor, ">= 1");
  Positive("masking.prosody_channels", masking.prosody_channels);
  Positive("masking.prosody_layers", masking.prosody_layers);
  if (masking.prosody_kernel < 1 || masking.prosody_kernel % 2 == 0)
    Bad("masking.prosody_kernel", masking.prosody_kernel, "an odd size >= 1");
  PositiveReal("masking.prosody_temperature", masking.prosody_temperature);

  InUnit("distillation.ema_momentum", distillation.ema_momentum);
  InUnit("distillation.ema_momentum_final", distillation.ema_momentum_final);
  PositiveReal("distillation.student_temp", distillation.student_temp);
  PositiveReal("distillation.teacher_temp", distillation.teacher_temp);
  PositiveReal("distillation.teacher_temp_start", distillation.teacher_temp_start);
  if (distillation.teacher_temp_warmup_steps < 0)
    Bad("distillation.teacher_temp_warmup_steps", distillation.teacher_temp_warmup_steps, ">= 0");
  InUnit("distillation.centre_momentum", distillation.centre_momentum);
  InUnit("distillation.modality_dropout", distillation.modality_dropout);
  for (auto [key, w] : {std::pair{"distillation.reg_weight", distillation.reg_weight},
                        std::pair{"distillation.cls_weight", distillation.cls_weight},
                        std::pair{"distillation.prosody_weight", distillation.prosody_weight}})
    if (!(w >= 0) || !std::isfinite(w)) Bad(key, w, "a weight >= 0");
}

MaseConfig LoadMaseModelConfig(const std::string& file, const std::vector<std::string>& sets) {
  const MaseConfig defaults;
  Json j = Json::object();
  if (!file.empty()) {
    j = LoadJsonFile(file);
    ETHEAD_CHECK(j.is_object() && j.contains("model") && j["model"].is_object(), "'", file,
                 "': expected a JSON object with a \"model\" object (configs/mase.json)");
  }
  // The file's model section over the defaults; sibling sections pass as they are.
  Json model = ToJson(defaults);
  if (!file.empty()) MergeJson(model, j["model"], "'" + file + "'");
  j["model"] = model;
  for (const auto& s : sets) {
    ETHEAD_CHECK(s.rfind("model.", 0) == 0, "--set ", s,
                 ": this command reads the \"model\" section only (model.<key>=<value>)");
    ApplyOverride(j, s);
  }
  return WithContext(file.empty() ? "mase config" : "mase config '" + file + "'",
                     [&] { return FromJson<MaseConfig>(j["model"], "model", defaults); });
}

}  // namespace ethead::mase
