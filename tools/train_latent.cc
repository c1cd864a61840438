// ethead train-latent: the joint speech–motion latent space, the motion
// encoders E_fm and E_hm trained contrastively against the frozen MASE speech
// encoder (docs/latent.md).
#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/train/latent_train.h"
#include "run_command.h"

namespace ethead::tools {

int TrainLatentMain(int argc, char** argv) {
  train::LatentTrainOptions o;
  ArgParser args(
      "ethead train-latent",
      "train-latent --config configs/latent.json|configs/latent_tiny.json --encoder <exported "
      "MASE> --data <3D clips> --output <run folder> [--val <3D clips>] [--resume] "
      "[--distributed] [--set key=value ...]",
      "Trains the motion encoders of the joint speech-motion latent space: E_fm (expression + "
      "jaw) and E_hm (head pose, 6D) learn, by symmetric InfoNCE, to match the frozen MASE "
      "speech encoder's mean feature of the same 32-frame window, the batch's other windows "
      "the negatives. The speech features of every clip are computed once. The run folder "
      "receives config.json, log.jsonl (losses, in-batch top-1, lr, windows/s; with --val the "
      "held-out retrieval top-1 / top-5 among 64 windows) and checkpoints/step_<N> (written "
      "atomically, the newest train.keep_checkpoints kept). A killed run continues bit for bit "
      "with --resume. The run (or a checkpoint) is what `ethead eval --latent` and the "
      "generators' L_emo load. With --distributed (torchrun), each process encodes its rows of "
      "the global batch and InfoNCE runs over the gathered batch.");
  ConfigArgs<train::LatentTrainConfig> cfg(args,
                                           "latent-space configuration (configs/latent.json)");
  args.AddString("encoder", &o.encoder, "`ethead export-encoder` folder: the frozen MASE",
                 /*required=*/true);
  args.AddString("data", &o.data, "3D clip folder (<clip>.npz beside <clip>.wav)",
                 /*required=*/true);
  args.AddString("val", &o.val, "held-out 3D clip folder for the retrieval figures");
  AddRunOptions(args, &o);
  args.SetEpilog(
      "examples:\n"
      "  ethead train-latent --config configs/latent_tiny.json --encoder mase-enc --data clips \\\n"
      "      --output runs/latent-tiny\n"
      "  ethead train-latent --encoder mase-enc --data clips --output runs/latent-tiny --resume\n");
  if (!args.Parse(argc, argv)) return 0;
  if (o.resume) cfg.SetDefaultFile(o.output + "/config.json");
  return ReportRun(train::TrainLatent(cfg.Resolve(), o));
}

}  // namespace ethead::tools
