// ethead export-encoder: the teacher's speech encoder out of a MASE
// pre-training run (docs/mase-training.md).
#include "ethead/train/export_encoder.h"

#include <cstdio>
#include <string>

#include "commands.h"
#include "ethead/core/args.h"

namespace ethead::tools {

int ExportEncoderMain(int argc, char** argv) {
  std::string run, checkpoint, output;
  ArgParser args("ethead export-encoder",
                 "export-encoder --run <pretrain run folder> [--checkpoint step_N|N] "
                 "--output <folder>",
                 "Writes the speech encoder of a `ethead pretrain` checkpoint (the teacher's "
                 "audio branch and fusion with its placeholder tokens) as <folder>/"
                 "model.safetensors + config.json, with export.json naming the checkpoint. "
                 "The folder must be new, empty or an earlier export; it appears complete or "
                 "not at all. `ethead embed --model mase --weights <folder>/model.safetensors` "
                 "and mase::SpeechEncoder::Load read it.");
  args.AddString("run", &run, "pre-training run folder", /*required=*/true);
  args.AddString("checkpoint", &checkpoint, "checkpoint name or step (default: the newest)");
  args.AddString("output", &output, "encoder folder to write", /*required=*/true);
  args.SetEpilog(
      "examples:\n"
      "  ethead export-encoder --run runs/mase-tiny --output mase/\n"
      "  ethead export-encoder --run runs/mase --checkpoint step_00050000 --output mase-50k/\n");
  if (!args.Parse(argc, argv)) return 0;
  const train::ExportedEncoder r = train::ExportSpeechEncoder(run, checkpoint, output);
  std::printf("wrote %s: the teacher's speech encoder of %s (step %lld, %lld-dim features)\n",
              output.c_str(), r.checkpoint.c_str(), static_cast<long long>(r.step),
              static_cast<long long>(r.dim));
  return 0;
}

}  // namespace ethead::tools
