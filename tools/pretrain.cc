// ethead pretrain: MASE's audio-visual self-distillation on an `ethead prep av`
// cache (docs/mase-training.md).
#include "ethead/train/pretrain.h"

#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "run_command.h"

namespace ethead::tools {

int PretrainMain(int argc, char** argv) {
  train::PretrainOptions o;
  ArgParser args(
      "ethead pretrain",
      "pretrain --config configs/mase.json|configs/mase_tiny.json --data <cache> "
      "--output <run folder> [--resume] [--distributed] [--set key=value ...]",
      "Pre-trains MASE, the motion-aligned speech encoder: student and teacher see the cache's "
      "audio-visual windows, the student with emotion-aware masks, the teacher whole; "
      "L_reg + L_cls (Algorithm 1) train the student and the teacher follows as its EMA. The "
      "run folder receives config.json, log.jsonl (losses, teacher entropy, centre norm, "
      "prototypes in use, mask statistics, lr, clips/s) and checkpoints/step_<N> (written "
      "atomically, the newest train.keep_checkpoints kept). A killed run continues bit for bit "
      "with --resume. `ethead export-encoder` takes the teacher's speech encoder out of a run. "
      "With --distributed, one process per device (torchrun): each draws its rows of the "
      "global batch, the masks are drawn for the whole batch, and the run computes what one "
      "process computes.");
  ConfigArgs<train::PretrainConfig> cfg(args, "pre-training configuration (configs/mase.json)");
  args.AddString("data", &o.data, "audio-visual cache of `ethead prep av`", /*required=*/true);
  AddRunOptions(args, &o);
  args.SetEpilog(
      "examples:\n"
      "  ethead pretrain --config configs/mase_tiny.json --data av-cache --output runs/mase-tiny\n"
      "  ethead pretrain --data av-cache --output runs/mase-tiny --resume\n"
      "  ethead pretrain --config configs/mase.json --data av-cache --output runs/mase \\\n"
      "      --set train.device=cuda --set train.steps=200000\n"
      "  torchrun --nproc-per-node 8 --no-python ethead pretrain --distributed ...\n");
  if (!args.Parse(argc, argv)) return 0;
  // A resumed run without --config continues with the run's own config.
  if (o.resume) cfg.SetDefaultFile(o.output + "/config.json");
  return ReportRun(train::Pretrain(cfg.Resolve(), o));
}

}  // namespace ethead::tools
