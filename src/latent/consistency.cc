#include "ethead/latent/consistency.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <utility>

#include "ethead/audio/decode.h"
#include "ethead/audio/media.h"
#include "ethead/core/error.h"
#include "ethead/core/progress.h"
#include "ethead/core/rates.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/sequence.h"

namespace ethead::latent {
namespace fs = std::filesystem;

std::string FindClipAudio(const std::string& sequence, const std::string& name,
                          const std::string& audio_dir) {
  for (const std::string& ext : audio::AudioFileExtensions()) {
    fs::path p = audio_dir.empty() ? fs::path(sequence) : fs::path(audio_dir) / (name + ".npz");
    p.replace_extension(ext);
    if (fs::is_regular_file(p)) return p.string();
  }
  return "";
}

Json SpeechMotionConsistency(const LatentSpace& space, const mase::SpeechEncoder& encoder,
                             const std::vector<ConsistencyClip>& clips) {
  ETHEAD_CHECK(encoder.dim() == space.dim(), "latent consistency: the speech encoder has width ",
               encoder.dim(), ", the latent space ", space.dim());
  ETHEAD_CHECK(!clips.empty(), "latent consistency: no clips");
  const int64_t w = space.window(), jaw = space.config().jaw_dims;
  c10::NoGradGuard no_grad;
  double sum[4] = {0, 0, 0, 0};  // pred face, pred head, gt face, gt head
  int64_t windows = 0;
  Progress progress("speech-motion consistency", static_cast<int64_t>(clips.size()), "clips");
  for (const ConsistencyClip& c : clips) {
    WithContext("clip '" + c.name + "'", [&] {
      const flame::FlameSequence gt = flame::ReadFlameSequence(c.gt);
      const flame::FlameSequence pred = flame::ReadFlameSequence(c.pred);
      ETHEAD_CHECK(std::abs(gt.fps - kMotionFps) < 1e-6, "'", c.gt, "' is at ", gt.fps,
                   " fps; the latent space works at ", kMotionFps);
      ETHEAD_CHECK(pred.frames() >= gt.frames(), "'", c.pred, "' has ", pred.frames(),
                   " frames, its ground truth '", c.gt, "' ", gt.frames());
      const at::Tensor speech = encoder.Encode(audio::LoadSpeechFile(c.audio, kSpeechRate));
      ETHEAD_CHECK(std::abs(speech.size(0) - gt.frames()) <= 1, "audio '", c.audio, "' lasts ",
                   speech.size(0), " frames, its ground truth '", c.gt, "' ", gt.frames());
      const int64_t t = std::min(speech.size(0), gt.frames());
      auto face = [&](const flame::FlameSequence& s) {
        return at::cat({s.exp.narrow(0, 0, t), s.jaw.narrow(0, 0, t).narrow(1, 0, jaw)}, 1)
            .to(at::kFloat);
      };
      auto head = [&](const flame::FlameSequence& s) {
        return flame::MatrixToSixD(flame::AxisAngleToMatrix(s.neck.narrow(0, 0, t).to(at::kFloat)));
      };
      const at::Tensor motion[4] = {face(pred), head(pred), face(gt), head(gt)};
      std::vector<int64_t> starts;
      for (int64_t s = 0; s + w <= t; s += w) starts.push_back(s);
      const int64_t len = starts.empty() ? t : w;
      if (starts.empty()) starts.push_back(0);
      auto windows_of = [&](const at::Tensor& x) {
        std::vector<at::Tensor> v;
        for (int64_t s : starts) v.push_back(x.narrow(0, s, len));
        return at::stack(v);
      };
      const at::Tensor sp = space.Speech(windows_of(speech));
      for (int i = 0; i < 4; ++i) {
        const at::Tensor m = windows_of(motion[i]);
        const at::Tensor e = (i % 2 == 0) ? space.Face(m) : space.Head(m);
        sum[i] += (sp * e).sum(-1).sum().item<double>();
      }
      windows += static_cast<int64_t>(starts.size());
    });
    progress.Advance();
  }
  progress.Finish();
  const double n = static_cast<double>(windows);
  return {{"clips", clips.size()},
          {"windows", windows},
          {"window", w},
          {"pred", {{"face", sum[0] / n}, {"head", sum[1] / n}}},
          {"gt", {{"face", sum[2] / n}, {"head", sum[3] / n}}},
          {"latent", space.source()},
          {"encoder", space.encoder_fingerprint()}};
}

std::string ConsistencyMarkdown(const Json& r) {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "\n### Speech–motion consistency (latent space)\n\n"
                "Mean cos(E_sp(speech), E(motion)) over %lld windows of %lld frames (%lld clips); "
                "1 = the motion sits where the speech points, 0 = unrelated.\n\n"
                "| motion | face cos(E_sp, E_fm) | head cos(E_sp, E_hm) |\n"
                "| --- | ---: | ---: |\n"
                "| predicted | %.4f | %.4f |\n"
                "| ground truth | %.4f | %.4f |\n",
                static_cast<long long>(r["windows"].get<int64_t>()),
                static_cast<long long>(r["window"].get<int64_t>()),
                static_cast<long long>(r["clips"].get<int64_t>()), r["pred"]["face"].get<double>(),
                r["pred"]["head"].get<double>(), r["gt"]["face"].get<double>(),
                r["gt"]["head"].get<double>());
  return buf;
}

namespace {

LatentSpace LoadSpaceWithEncoder(const std::string& latent_run, std::string* encoder_dir) {
  LatentSpace space = LatentSpace::Load(latent_run);
  if (encoder_dir->empty()) {
    const Json j = LoadJsonFile(space.source() + "/config.json");
    *encoder_dir = j["encoder"].value("dir", std::string());
    ETHEAD_CHECK(!encoder_dir->empty(), "'", space.source(),
                 "/config.json' names no encoder.dir: pass --encoder");
  }
  space.RequireEncoder(*encoder_dir);
  return space;
}

}  // namespace

ConsistencyScorer::ConsistencyScorer(const std::string& latent_run, std::string encoder_dir,
                                     const std::string& audio_dir,
                                     std::vector<ConsistencyClip> clips, c10::Device device)
    : space_(LoadSpaceWithEncoder(latent_run, &encoder_dir)),
      encoder_(mase::SpeechEncoder::Load(encoder_dir, device)),
      clips_(std::move(clips)) {
  for (ConsistencyClip& c : clips_) {
    c.audio = FindClipAudio(c.gt, c.name, audio_dir);
    ETHEAD_CHECK(!c.audio.empty(), "--latent: no audio for clip '", c.name, "' (",
                 audio_dir.empty() ? "beside " + c.gt : "in " + audio_dir, ")");
  }
}

Json ConsistencyScorer::Score() const { return SpeechMotionConsistency(space_, encoder_, clips_); }

}  // namespace ethead::latent
