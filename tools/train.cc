// ethead train: the two cascaded diffusion generators on a folder of 3D clips.
#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/logging.h"
#include "ethead/train/trainer.h"
#include "run_command.h"

namespace ethead::tools {

int TrainMain(int argc, char** argv) {
  train::TrainOptions o;
  ArgParser args(
      "ethead train",
      "train --config configs/talking_head.json --data <folder> [--val <folder>] "
      "--output <run folder> [--cache <folder>] [--val-cache <folder>] [--resume] "
      "[--distributed] [--set key=value ...]",
      "Trains the face and head diffusion generators on FLAME sequences (<clip>.npz with "
      "exp, jaw, neck, shape, fps beside <clip>.wav). The run folder receives config.json, "
      "log.jsonl (one JSON record per log step, validation and baseline), val_metrics.md and "
      "checkpoints/step_<N> (written atomically, the newest train.keep_checkpoints kept). "
      "A killed run continues exactly where its last checkpoint left it with --resume. "
      "With --distributed, start one process per device with RANK, WORLD_SIZE, LOCAL_RANK, "
      "MASTER_ADDR and MASTER_PORT set (torchrun sets them); train.batch is the global batch.");
  ConfigArgs<train::RunConfig> cfg(args, "run configuration (configs/talking_head.json)");
  args.AddString("data", &o.data, "training clips folder", /*required=*/true);
  args.AddString("val", &o.val, "validation clips folder (metrics every train.validate_every)");
  args.AddString("cache", &o.cache, "speech features of --data from `ethead prep 3d`");
  args.AddString("val-cache", &o.val_cache, "speech features of --val from `ethead prep 3d`");
  AddRunOptions(args, &o);
  args.SetEpilog(
      "examples:\n"
      "  ethead train --config configs/talking_head_tiny.json --data corpus/train \\\n"
      "      --val corpus/val --output runs/tiny\n"
      "  ethead train --config configs/talking_head_tiny.json --data corpus/train \\\n"
      "      --output runs/tiny --resume\n"
      "  torchrun --nproc-per-node 2 --no-python ethead train --distributed ...\n");
  if (!args.Parse(argc, argv)) return 0;
  // A resumed run without --config continues with the run's own config.
  if (o.resume) cfg.SetDefaultFile(o.output + "/config.json");
  return ReportRun(train::Train(cfg.Resolve(), o));
}

}  // namespace ethead::tools
