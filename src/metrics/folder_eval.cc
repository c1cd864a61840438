#include "ethead/metrics/folder_eval.h"

#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/io/npy.h"
#include "ethead/io/output_policy.h"
#include "tensor_util.h"

namespace ethead::metrics {
namespace fs = std::filesystem;

namespace {

std::map<std::string, std::string> NpzFiles(const std::string& dir, const char* side) {
  std::error_code ec;
  ETHEAD_CHECK(fs::is_directory(dir, ec), side, " folder '", dir, "' does not exist");
  // Clips anywhere below the folder (symlinked folders followed, each real
  // folder once), named by their path relative to it without the extension,
  // so nested layouts (e.g. Actor_NN/ subfolders) match between ground truth
  // and prediction.
  std::map<std::string, std::string> out;
  const fs::path root(dir);
  for (const std::string& file : io::ListFiles(dir, {".npz"}))
    out[fs::path(file).lexically_relative(root).replace_extension().generic_string()] = file;
  ETHEAD_CHECK(!out.empty(), side, " folder '", dir, "' holds no .npz sequence file");
  return out;
}

std::string ListSome(const std::vector<std::string>& names) {
  std::string s;
  for (size_t i = 0; i < names.size() && i < 10; ++i) s += (i ? ", " : "") + names[i];
  if (names.size() > 10) s += StrCat(", ... (", names.size(), " in all)");
  return s;
}

}  // namespace

std::vector<SequencePair> MatchSequenceFolders(const std::string& gt_dir,
                                               const std::string& pred_dir) {
  const auto gt = NpzFiles(gt_dir, "ground-truth");
  const auto pred = NpzFiles(pred_dir, "prediction");
  std::vector<std::string> only_gt, only_pred;
  std::vector<SequencePair> pairs;
  for (const auto& [name, path] : gt) {
    auto it = pred.find(name);
    if (it == pred.end()) {
      only_gt.push_back(name);
    } else {
      pairs.push_back({name, path, it->second});
    }
  }
  for (const auto& [name, path] : pred) {
    if (!gt.count(name)) only_pred.push_back(name);
  }
  if (!only_gt.empty() || !only_pred.empty()) {
    std::string msg = StrCat("ground truth '", gt_dir, "' and prediction '", pred_dir,
                             "' do not hold the same clips:");
    if (!only_gt.empty()) msg += StrCat(" no prediction for ", ListSome(only_gt), ";");
    if (!only_pred.empty()) msg += StrCat(" no ground truth for ", ListSome(only_pred), ";");
    msg.pop_back();
    ETHEAD_FAIL(msg);
  }
  return pairs;
}

SequenceSample MakeSample(const SequenceSkinner& skinner, const std::string& name,
                          const std::string& emotion, const Motion& gt, const Motion& pred,
                          const at::Tensor& shape, bool face, bool head) {
  SequenceSample s;
  s.name = name;
  s.emotion = emotion;
  if (face) {
    s.gt_vertices = skinner.FaceVertices(gt.exp, gt.jaw, shape);
    s.pred_vertices = skinner.FaceVertices(pred.exp, pred.jaw, shape);
    s.templ = skinner.Template(shape);
  }
  if (head) {
    s.gt_rotations = gt.neck;
    s.pred_rotations = pred.neck;
    s.gt_joints = skinner.HeadJoints(gt.exp, gt.jaw, gt.neck, shape);
    s.pred_joints = skinner.HeadJoints(pred.exp, pred.jaw, pred.neck, shape);
  }
  return s;
}

MetricsReport EvaluateFolders(const std::string& gt_dir, const std::string& pred_dir,
                              const SequenceSkinner& skinner, const Regions& regions,
                              const MetricsConfig& config, const FolderEvalOptions& options) {
  ETHEAD_CHECK(options.face || options.head, "evaluation: neither face nor head metrics asked for");
  c10::InferenceMode guard;
  const auto pairs = MatchSequenceFolders(gt_dir, pred_dir);
  Evaluator ev(config, regions);
  Progress progress("eval", static_cast<int64_t>(pairs.size()), "seq");
  for (const auto& p : pairs) {
    WithContext(StrCat("clip '", p.name, "' ('", p.gt_path, "' vs '", p.pred_path, "')"), [&] {
      const flame::FlameSequence gt = flame::ReadFlameSequence(p.gt_path);
      const flame::FlameSequence pred = flame::ReadFlameSequence(p.pred_path);
      ETHEAD_CHECK(std::abs(gt.fps - pred.fps) < 1e-6, "ground truth is at ", gt.fps,
                   " fps, the prediction at ", pred.fps);
      {
        const bool same =
            pred.shape.sizes() == gt.shape.sizes() &&
            pred.shape.to(at::kDouble).allclose(gt.shape.to(at::kDouble), /*rtol=*/0.0, 1e-6);
        if (!same) {
          spdlog::warn(
              "clip '{}': the prediction's shape differs from the ground truth's; "
              "both are evaluated with the ground truth's",
              p.name);
        }
      }
      ev.Add(MakeSample(skinner, p.name, options.emotion_of ? options.emotion_of(p.name) : "",
                        {gt.exp, gt.jaw, gt.neck}, {pred.exp, pred.jaw, pred.neck}, gt.shape,
                        options.face, options.head));
    });
    progress.Advance();
  }
  progress.Finish();
  return ev.Finish();
}

}  // namespace ethead::metrics
