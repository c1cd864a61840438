// ethead eval: the paper's metrics table for folders of predicted and
// ground-truth FLAME sequences.
#include <cstdio>
#include <memory>
#include <vector>

#include "commands.h"
#include "ethead/core/config.h"
#include "ethead/core/config_args.h"
#include "ethead/core/device.h"
#include "ethead/data/protocols.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/regions.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/latent/consistency.h"
#include "ethead/metrics/flame_skinner.h"
#include "ethead/metrics/folder_eval.h"

namespace ethead::tools {

int EvalMain(int argc, char** argv) {
  std::string flame_path, regions_path, gt, pred, output, markdown, device = "cpu";
  std::string latent_run, encoder_dir, audio_dir;
  ArgParser args("ethead eval",
                 "ethead eval --flame model.npz --regions regions.npz --gt <folder> "
                 "--pred <folder> --output report.json [--markdown report.md] [options]",
                 "Computes LVE, EVE, FDD (zero head pose), BA and FID_k (head motion) over "
                 "the sequence files <clip>.npz of two folders, matched by name; predictions "
                 "are cut to the ground-truth length. Writes a JSON report and optionally the "
                 "paper's table in Markdown (LVE x1e-5, EVE x1e-6, FDD x1e-7, BA x1e-1, "
                 "FID x1e-2). Definitions: docs/metrics.md.");
  args.AddString("flame", &flame_path, "FLAME model .npz (scripts/convert_flame.py)", true);
  args.AddString("regions", &regions_path, "vertex regions .npz (lips, eye_region, forehead)",
                 true);
  args.AddString("gt", &gt, "folder of ground-truth sequence .npz files", true);
  args.AddString("pred", &pred, "folder of predicted sequence .npz files", true);
  args.AddString("output", &output, "JSON report to write", true);
  args.AddString("markdown", &markdown, "also write the Markdown table here");
  ConfigArgs<metrics::MetricsConfig> cfg(args, "metrics config JSON (see MetricsConfig)");
  cfg.Flag("per-emotion", "per_emotion", true, "add one row per emotion (RAVDESS / MEAD names)");
  cfg.Flag("signed-fdd", "fdd_signed", true, "CodeTalker's signed FDD instead of |D_gt - D_pred|");
  args.AddString("device", &device,
                 "auto, cpu or cuda[:N] for the skinning and, with --latent, the speech encoder "
                 "(default cpu)");
  args.AddString("latent", &latent_run,
                 "train-latent run or checkpoint: adds the speech-motion consistency, the mean "
                 "cos(E_sp, E_fm) and cos(E_sp, E_hm) of the predicted and ground-truth motion "
                 "over 32-frame windows (docs/latent.md)");
  args.AddString("encoder", &encoder_dir,
                 "with --latent: the MASE export it was trained against (default: the one its "
                 "checkpoint names; a different encoder is refused)");
  args.AddString("audio", &audio_dir,
                 "with --latent: folder of <clip>.wav (default: beside the ground truth)");
  args.SetEpilog(
      "examples:\n"
      "  ethead eval --flame model.npz --regions regions.npz --gt data/test --pred out/test \\\n"
      "      --output report.json --markdown report.md --per-emotion\n"
      "  ethead eval --flame model.npz --regions regions.npz --gt data/test --pred out/test \\\n"
      "      --output report.json --latent runs/latent\n");
  if (!args.Parse(argc, argv)) return 0;
  const auto config = cfg.Resolve();
  // Both reports checked before any work, so a bad --markdown cannot fail
  // after the JSON is written.
  io::CheckOutputFile(output);
  io::CheckNoAlias(output, {flame_path, regions_path, gt, pred});
  if (!markdown.empty()) {
    io::CheckOutputFile(markdown);
    io::CheckNoAlias(markdown, {flame_path, regions_path, gt, pred, output});
  }
  ETHEAD_CHECK(!latent_run.empty() || (encoder_dir.empty() && audio_dir.empty()),
               "--encoder and --audio need --latent");
  // The latent space, its encoder and every clip's audio are checked before any work.
  std::unique_ptr<latent::ConsistencyScorer> consistency;
  if (!latent_run.empty()) {
    std::vector<latent::ConsistencyClip> clips;
    for (const metrics::SequencePair& p : metrics::MatchSequenceFolders(gt, pred))
      clips.push_back({p.name, p.gt_path, p.pred_path, ""});
    consistency = std::make_unique<latent::ConsistencyScorer>(latent_run, encoder_dir, audio_dir,
                                                              clips, ParseDevice(device));
  }
  const flame::FlameModel model = flame::FlameModel::Load(flame_path).To(ParseDevice(device));
  const flame::FlameRegions regions = flame::FlameRegions::Load(regions_path, model.num_vertices());
  const metrics::Regions r = metrics::Regions::FromFlame(regions);
  metrics::FolderEvalOptions options;
  options.emotion_of = data::EmotionOfClip;
  const metrics::MetricsReport report =
      metrics::EvaluateFolders(gt, pred, metrics::FlameSkinner(model), r, config, options);
  Json json = report.ToJson();
  std::string table = report.ToMarkdown();
  if (consistency) {
    const Json c = consistency->Score();
    json["latent_consistency"] = c;
    table += latent::ConsistencyMarkdown(c);
  }
  io::WriteFileAtomic(output, json.dump(2) + "\n");
  if (!markdown.empty()) io::WriteFileAtomic(markdown, table);
  std::printf("%s\nwrote %s%s%s\n", table.c_str(), output.c_str(), markdown.empty() ? "" : " and ",
              markdown.c_str());
  return 0;
}

}  // namespace ethead::tools
