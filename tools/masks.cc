// ethead masks: MASE's emotion-aware audio masks of one clip, drawn many
// times, and the visual masking ratio at given training steps (inspection and
// tests; docs/mase.md "Inspecting masks").
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/audio/features.h"
#include "ethead/core/args.h"
#include "ethead/core/error.h"
#include "ethead/io/npy.h"
#include "ethead/mase/config.h"
#include "ethead/mase/masking.h"

namespace ethead::tools {
namespace {

std::vector<int64_t> ParseSteps(const std::string& text) {
  std::vector<int64_t> steps;
  size_t pos = 0;
  while (pos <= text.size() && !text.empty()) {
    const size_t comma = std::min(text.find(',', pos), text.size());
    const std::string item = text.substr(pos, comma - pos);
    size_t used = 0;
    long long v = -1;
    try {
      v = std::stoll(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    ETHEAD_CHECK(used == item.size() && !item.empty() && v >= 0, "--steps ", text,
                 ": expected comma-separated steps >= 0, got '", item, "'");
    steps.push_back(v);
    pos = comma + 1;
  }
  return steps;
}

}  // namespace

int MasksMain(int argc, char** argv) {
  std::string config_file, input, output, steps_text;
  std::vector<std::string> sets;
  int64_t draws = 2000, seed = 0, total_steps = 0;
  ArgParser args("ethead masks",
                 "masks --config configs/mase.json --input <clip.wav> --draws N --seed S "
                 "--output masks.npz [--steps a,b,c] [--total-steps T] [--set model.key=value]",
                 "Draws N emotion-aware audio masks of the clip's first MASE window and writes "
                 "patch_saliency (time patches,), audio_mask (N, time patches, frequency patches; "
                 "bool, true = masked), and with --steps the visual masking ratio at those "
                 "training steps: steps (S,), visual_ratio (S,) and total_steps.");
  args.AddString("config", &config_file,
                 "MASE config (its \"model\" section); default: the paper's");
  args.AddRepeated("set", &sets,
                   "override one key of the model section, e.g. --set "
                   "model.masking.uniform_weight=0 (repeatable)");
  args.AddString("input", &input, "audio file (any format libsndfile reads)", /*required=*/true);
  args.AddString("output", &output, ".npz to write", /*required=*/true);
  args.AddInt("draws", &draws, "number of masks to draw (default 2000)");
  args.AddInt("seed", &seed, "seed of the draws (default 0)");
  args.AddString("steps", &steps_text, "training steps at which to report the visual ratio");
  args.AddInt("total-steps", &total_steps,
              "training length of the visual ratio schedule (default: the last of --steps)");
  args.SetEpilog(
      "examples:\n"
      "  ethead masks --config configs/mase.json --input speech.wav --draws 2000 --seed 1 \\\n"
      "      --output masks.npz --steps 0,5000,10000\n"
      "  ethead masks --config configs/mase_tiny.json --input speech.wav --draws 100 \\\n"
      "      --output uniform.npz --set model.masking.audio_masking=uniform\n");
  if (!args.Parse(argc, argv)) return 0;
  const mase::MaseConfig config = mase::LoadMaseModelConfig(config_file, sets);
  const std::vector<int64_t> steps = ParseSteps(steps_text);
  if (total_steps == 0 && !steps.empty()) total_steps = std::max<int64_t>(1, steps.back());
  ETHEAD_CHECK(steps.empty() || total_steps >= 1, "--total-steps must be >= 1, got ", total_steps);

  audio::FeatureConfig features;
  features.mel = config.audio.mel;
  const audio::Features f = audio::FeatureExtractor(features).ComputeFile(input);
  const mase::MaskDraws m = mase::DrawMasks(config, f.saliency, draws, static_cast<uint64_t>(seed),
                                            steps, total_steps, input);
  io::TensorMap out{{"patch_saliency", m.patch_saliency}, {"audio_mask", m.audio_mask}};
  if (!steps.empty()) {
    out["steps"] = m.steps;
    out["visual_ratio"] = m.visual_ratio;
    out["total_steps"] = at::scalar_tensor(m.total_steps, at::kLong);
  }
  io::WriteNpz(output, out);
  std::printf("%s: %lld masks of %lld x %lld patches, %lld masked each\n", output.c_str(),
              static_cast<long long>(draws), static_cast<long long>(config.TimePatches()),
              static_cast<long long>(config.FreqPatches()),
              static_cast<long long>(config.AudioMasked()));
  return 0;
}

}  // namespace ethead::tools
