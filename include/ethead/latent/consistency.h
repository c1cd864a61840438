// Speech–motion consistency, the metric `ethead eval --latent` adds: over
// non-overlapping windows of the latent space's length (a clip shorter than a
// window is one window of its length), the mean cosine between E_sp of the
// clip's speech and E_fm / E_hm of the predicted motion, and of the ground
// truth for scale. No anchor reports it; it scores emotional coherence
// without a user study (docs/latent.md).
#ifndef ETHEAD_LATENT_CONSISTENCY_H_
#define ETHEAD_LATENT_CONSISTENCY_H_

#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"

namespace ethead::latent {

struct ConsistencyClip {
  std::string name;
  std::string gt, pred;  // sequence files (flame/sequence.h); the prediction is cut to gt's length
  std::string audio;     // the clip's speech
};

// The sums over every window of `clips`, then the means:
// {"clips", "windows", "window", "pred": {"face", "head"}, "gt": {"face",
//  "head"}, "latent": <source>, "encoder": <fingerprint>}. Errors name the
// file (a sequence that does not read, audio whose length differs from the
// ground truth's by more than one frame).
Json SpeechMotionConsistency(const LatentSpace& space, const mase::SpeechEncoder& encoder,
                             const std::vector<ConsistencyClip>& clips);

// The clip's audio beside `sequence` (the same stem, any audio extension
// audio::AudioFileExtensions knows), or under `audio_dir`/<name>.<ext> when
// `audio_dir` is non-empty; "" when none exists.
std::string FindClipAudio(const std::string& sequence, const std::string& name,
                          const std::string& audio_dir);

// A Markdown section of the result of SpeechMotionConsistency.
std::string ConsistencyMarkdown(const Json& result);

// The consistency as `ethead eval --latent` scores a folder of predictions,
// with everything loaded and checked when it is made, before any other work:
// the latent space (a train-latent run or checkpoint folder), the MASE export
// it was trained against (`encoder_dir`, or the one the run's config.json
// names; RequireEncoder checks it), and every clip's audio (FindClipAudio
// with `audio_dir`; an error names a clip that has none).
class ConsistencyScorer {
 public:
  // `clips`: name, gt and pred of each clip; their audio is found here.
  ConsistencyScorer(const std::string& latent_run, std::string encoder_dir,
                    const std::string& audio_dir, std::vector<ConsistencyClip> clips,
                    c10::Device device = c10::kCPU);
  // SpeechMotionConsistency of the clips.
  Json Score() const;

 private:
  LatentSpace space_;
  mase::SpeechEncoder encoder_;
  std::vector<ConsistencyClip> clips_;
};

}  // namespace ethead::latent

#endif  // ETHEAD_LATENT_CONSISTENCY_H_
