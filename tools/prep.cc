// ethead prep 3d: cache the speech features of a folder of 3D clips.
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/train/trainer.h"

namespace ethead::tools {

int PrepAvMain(int argc, char** argv);  // `prep av`: tools/prep_av.cc

int PrepMain(int argc, char** argv) {
  if (argc >= 1 && std::string(argv[0]) == "av") return PrepAvMain(argc - 1, argv + 1);
  if (argc < 1 || std::string(argv[0]) != "3d") {
    std::fprintf(
        stderr,
        "usage: ethead prep 3d --config <run config> --data <folder> --output <cache>\n"
        "       ethead prep av --input <videos> --output <cache> [options]\n"
        "  3d: the speech features of the generators' 3D clips, once (docs/talking-head.md)\n"
        "  av: the audio-visual cache MASE pre-trains on (docs/mase-data.md)\n"
        "`ethead prep 3d --help` and `ethead prep av --help` tell their options.\n");
    return argc >= 1 && (std::string(argv[0]) == "--help" || std::string(argv[0]) == "-h") ? 0 : 2;
  }
  std::string data, output, device = "auto";
  ArgParser args("ethead prep 3d",
                 "prep 3d --config <run config> --data <folder> --output <cache folder> "
                 "[--device auto|cpu|cuda[:N]] [--set key=value ...]",
                 "Computes the speech features the run config's model.features names (WavLM "
                 "and emotion2vec from their weights, or the parameter-free mel / prosody "
                 "sources) for every clip of --data, once, as <cache>/<clip>.npz (content, "
                 "emotion at 25 fps) plus <cache>/features.json. `ethead train --cache` then "
                 "skips the backbones (the frozen-backbone mode).");
  ConfigArgs<train::RunConfig> cfg(args, "run configuration (configs/talking_head.json)");
  args.AddString("data", &data, "clips folder", /*required=*/true);
  args.AddString("output", &output, "cache folder", /*required=*/true);
  args.AddString("device", &device, "where the backbones run");
  if (!args.Parse(argc - 1, argv + 1)) return 0;
  const auto config = cfg.Resolve();
  const model::SpeechFeaturizer featurizer(config.model.features, device);
  const int64_t n = data::WriteFeatureCache(data, output, featurizer);
  std::printf("%lld clip(s): features in '%s'\n", static_cast<long long>(n), output.c_str());
  return 0;
}

}  // namespace ethead::tools
