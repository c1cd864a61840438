// Evaluation of two folders of sequence files, the library side of
// `ethead eval`: pair ground-truth and predicted `<clip>.npz` files by name,
// read FLAME parameters in the shared sequence format (flame::ReadFlameSequence:
// exp [T,50], jaw [T,3], neck [T,3], shape [100], fps), turn them into vertices and joint
// trajectories through a SequenceSkinner, and run the Evaluator.
//
// The skinning is an interface so that this code does not depend on how FLAME
// is implemented: `ethead eval` passes the flame component's LBS; tests pass a
// small synthetic model.
#ifndef ETHEAD_METRICS_FOLDER_EVAL_H_
#define ETHEAD_METRICS_FOLDER_EVAL_H_

#include <ATen/core/Tensor.h>

#include <functional>
#include <string>
#include <vector>

#include "ethead/flame/sequence.h"
#include "ethead/metrics/evaluator.h"

namespace ethead::metrics {

struct SequencePair {
  std::string name;  // the clip's path below its folder without ".npz" (e.g. "Actor_08/03-01-...")
  std::string gt_path, pred_path;
};

// Pairs <gt_dir>/<clip>.npz with <pred_dir>/<clip>.npz, <clip> being a path
// below the folder (subfolders and symlinked folders included), sorted. Throws
// when a folder is missing or holds no .npz, and when a clip is on one side
// only (listing the unmatched names of both sides).
std::vector<SequencePair> MatchSequenceFolders(const std::string& gt_dir,
                                               const std::string& pred_dir);

class SequenceSkinner {
 public:
  virtual ~SequenceSkinner() = default;
  // Vertices at zero head pose (T, V, 3), metres: exp (T, E), jaw (T, 3), shape (S).
  virtual at::Tensor FaceVertices(const at::Tensor& exp, const at::Tensor& jaw,
                                  const at::Tensor& shape) const = 0;
  // The subject's neutral template (V, 3): zero expression, zero pose.
  virtual at::Tensor Template(const at::Tensor& shape) const = 0;
  // Joint trajectories for FID_k (T, J, 3) after skinning with the head
  // rotation `neck` (T, 3): FLAME's jaw and both eye joints.
  virtual at::Tensor HeadJoints(const at::Tensor& exp, const at::Tensor& jaw,
                                const at::Tensor& neck, const at::Tensor& shape) const = 0;
};

// The FLAME motion of one sequence: exp (T, E), jaw (T, 3), neck (T, 3) axis-angle.
struct Motion {
  at::Tensor exp, jaw, neck;
};

// One sequence as the Evaluator takes it: ground truth and prediction skinned
// with the subject's `shape` (the ground truth's), the face at zero head pose
// (with `face`), the head rotations and joint trajectories (with `head`).
SequenceSample MakeSample(const SequenceSkinner& skinner, const std::string& name,
                          const std::string& emotion, const Motion& gt, const Motion& pred,
                          const at::Tensor& shape, bool face = true, bool head = true);

struct FolderEvalOptions {
  // Emotion label of a clip name ("" when unknown), for per-emotion reports;
  // `ethead eval` passes data::EmotionOfClip.
  std::function<std::string(const std::string&)> emotion_of;
  bool face = true;  // LVE, EVE, FDD
  bool head = true;  // BA, FID_k
};

// Evaluates every matched pair. The ground truth's `shape` is used for both
// sides (the prediction is of the same subject; a prediction's own `shape`
// is ignored, with a warning when it differs). Throws naming the files when a
// file does not read as a sequence, when the frame rates disagree, and for a
// prediction shorter than its ground truth under the default length policy.
MetricsReport EvaluateFolders(const std::string& gt_dir, const std::string& pred_dir,
                              const SequenceSkinner& skinner, const Regions& regions,
                              const MetricsConfig& config, const FolderEvalOptions& options = {});

}  // namespace ethead::metrics

#endif  // ETHEAD_METRICS_FOLDER_EVAL_H_
