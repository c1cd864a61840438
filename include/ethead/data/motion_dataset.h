// The 3D training data of the talking-head generators: FLAME sequences in the
// docs/design.md format (<clip>.npz with exp, jaw, neck, shape, fps next to
// <clip>.wav) gathered from folder trees, their speech features (computed on
// load or read from an `ethead prep 3d` cache), the normalisation statistics
// of the network's motion space, and random training windows.
//
// Motion spaces (per frame):
//   face  (50 + J): expression, then the jaw rotation's first J components
//                   (J = 1: pitch, the paper's default; J = 3: full axis-angle)
//   head  (6):      the neck rotation in the 6D form of Zhou et al.
#ifndef ETHEAD_DATA_MOTION_DATASET_H_
#define ETHEAD_DATA_MOTION_DATASET_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/npy.h"
#include "ethead/model/motion_stats.h"
#include "ethead/model/speech_features.h"

namespace ethead::data {

// One clip on disk. `name` is its path below the root, without extension.
struct ClipFiles {
  std::string name, motion, audio;
};

// Every <clip>.npz below `root` (recursively, sorted by name) that has an
// audio file of the same stem beside it. `.npz` files without audio (feature
// caches, models) are skipped. Throws naming the folder when it is missing or
// holds no clip.
std::vector<ClipFiles> ListClips(const std::string& root);

struct MotionClip {
  std::string name;
  std::string emotion;          // from the file name (RAVDESS/MEAD), "" when unknown
  at::Tensor exp;               // (T, 50)
  at::Tensor jaw;               // (T, 3) axis-angle
  at::Tensor neck;              // (T, 3) axis-angle
  at::Tensor shape;             // (100,)
  at::Tensor content;           // (T, content_dim)
  at::Tensor emotion_features;  // (T, emotion_dim)
  at::Tensor enhancement;       // (T, enhancement_dim) input enhancement, or undefined
  at::Tensor mase;              // (T, D_mase) raw MASE frames (never normalised), or undefined
  at::Tensor audio;             // (samples,) 16 kHz, kept for backbone fine-tuning
  int64_t frames() const { return exp.size(0); }
};

// The face and head motion of a clip in the network's (unnormalised) layout.
at::Tensor FaceMotion(const MotionClip& clip, int64_t jaw_dims);  // (T, 50 + jaw_dims)
at::Tensor HeadMotion(const MotionClip& clip);                    // (T, 6)

struct LoadOptions {
  std::string cache;  // `ethead prep 3d` folder; empty = compute features now
  bool keep_audio = false;
};

// Loads every clip of `root`. Each motion file must have round(duration × 25)
// frames (± 1 is tolerated and cut or repeated to the audio's length; more is
// an error naming the file). Features come from `cache` when given (its
// features.json must equal `featurizer`'s config) or are computed.
std::vector<MotionClip> LoadClips(const std::string& root,
                                  const model::SpeechFeaturizer& featurizer,
                                  const LoadOptions& options = {});

// Writes the speech features of every clip of `root` to `cache`
// (<cache>/<name>.npz with content (T, C), emotion (T, C), and where the
// config has them enhancement (T, C) and mase (T, D)) and
// <cache>/features.json; behind `ethead prep 3d`. Returns the clips written.
int64_t WriteFeatureCache(const std::string& root, const std::string& cache,
                          const model::SpeechFeaturizer& featurizer);

// The statistics of `clips` (model/motion_stats.h): per channel over every
// training frame, the standard deviation floored at 1e-4 (a constant channel).
model::MotionStats ComputeMotionStats(const std::vector<MotionClip>& clips, int64_t jaw_dims);
// Standardises the speech features of `clips` in place.
void NormaliseFeatures(const model::MotionStats& stats, std::vector<MotionClip>& clips);

// A batch of training windows: prefix (T_p frames) then window (T_w).
struct WindowBatch {
  at::Tensor face;            // (B, L, face_dim) normalised
  at::Tensor head;            // (B, L, 6) normalised
  at::Tensor content;         // (B, L, content_dim)
  at::Tensor emotion;         // (B, L, emotion_dim)
  at::Tensor enhancement;     // (B, L, enhancement_dim) or undefined (prefix as emotion)
  at::Tensor mase;            // (B, L, D_mase) raw MASE frames or undefined
  at::Tensor shape;           // (B, 100)
  at::Tensor first;           // (B,) bool: the window opens its clip (learned start prefix)
  at::Tensor padding;         // (B, L) bool: true = padded frame (past the clip's end)
  at::Tensor exp, jaw, neck;  // (B, L, 50 | 3 | 3) ground truth of the L slots (clamped
                              // to frame 0 in a first window's prefix)
  at::Tensor audio;           // (B, samples of L frames) when the clips keep audio, else undefined
  // The diffusion draws of each window: q(x_t | x_0) noise and the step.
  at::Tensor face_noise;  // (B, T_w, face_dim)
  at::Tensor head_noise;  // (B, T_w, 6)
  at::Tensor timesteps;   // (B,) int64 in [1, num_timesteps]
  std::vector<std::string> names;
};

// Draws windows: clips in a shuffled order per epoch, a uniformly random
// start in [0, T − T_w] per clip (a start before T_p becomes 0, a first
// window), the diffusion step and the noise. Every draw is a function of
// (seed, epoch, position in the epoch's order) only, so the state is just
// (epoch, position): a resumed run draws the same windows, and `world`
// processes that each take every `world`-th position from `rank` on draw
// exactly the windows one process would draw with a `world`-times larger batch.
class WindowSampler {
 public:
  WindowSampler(const std::vector<MotionClip>& clips, const model::MotionStats& stats,
                int64_t jaw_dims, int64_t window, int64_t prefix, int64_t num_timesteps,
                uint64_t seed, int64_t rank = 0, int64_t world = 1);
  // `batch` windows for this rank: positions rank, rank + world, ... of the
  // global stream (an epoch ends when its order runs out; the next begins).
  WindowBatch Next(int64_t batch);
  Json State() const;
  void SetState(const Json& state);
  int64_t epoch() const;

 private:
  const std::vector<int64_t>& Order(int64_t epoch);
  const std::vector<MotionClip>& clips_;
  std::vector<at::Tensor> face_, head_;  // normalised per clip
  int64_t jaw_dims_, window_, prefix_, num_timesteps_, rank_, world_;
  uint64_t seed_;
  std::vector<int64_t> order_;
  int64_t order_epoch_ = -1;
  int64_t drawn_ = 0;  // windows drawn by all ranks together: epoch = drawn / clips
};

}  // namespace ethead::data

#endif  // ETHEAD_DATA_MOTION_DATASET_H_
