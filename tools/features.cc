// ethead features: log-Mel spectrogram, F0, voicing and saliency of one audio
// file or of every audio file in a folder tree, written as .npz.
#include "ethead/audio/features.h"

#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/config.h"
#include "ethead/core/logging.h"

namespace ethead::tools {

int FeaturesMain(int argc, char** argv) {
  std::string input, output, config_file;
  std::vector<std::string> sets;
  ArgParser args("ethead features",
                 "features --input <file|folder> --output <file.npz|folder> "
                 "[--config file.json] [--set key=value]...",
                 "Decodes audio (any format libsndfile reads), resamples it to mono at "
                 "mel.sample_rate and writes an .npz with mel (frames, n_mels), f0, voicing and "
                 "saliency (frames,) and frame_rate. A folder is processed recursively into a "
                 "mirrored folder of .npz files; files that fail are reported and skipped.");
  args.AddString("input", &input, "audio file or folder", /*required=*/true);
  args.AddString("output", &output, ".npz file (or folder) for a file; folder for a folder",
                 /*required=*/true);
  args.AddString("config", &config_file,
                 "JSON whose mel / f0 / saliency objects override configs/features.json");
  args.AddRepeated("set", &sets, "override one key, e.g. --set mel.n_mels=80");
  args.SetEpilog(
      "examples:\n"
      "  ethead features --input speech.wav --output speech.npz\n"
      "  ethead features --input corpus/ --output feats/ --config configs/features.json\n"
      "  ethead features --input a.flac --output a.npz --set f0.max_hz=400\n");
  if (!args.Parse(argc, argv)) return 0;

  const auto config = ResolveConfig<audio::FeatureConfig>(config_file, sets);
  const auto jobs = audio::PlanAudioJobs(input, output);
  const audio::FeatureExtractor extractor(config);
  const auto failures = audio::RunFeatureJobs(extractor, jobs);

  const size_t done = jobs.size() - failures.size();
  spdlog::info("{} of {} file(s) written to '{}'", done, jobs.size(), output);
  if (failures.empty()) return 0;
  std::fprintf(stderr, "ethead features: %zu of %zu file(s) failed:\n", failures.size(),
               jobs.size());
  for (const auto& f : failures) std::fprintf(stderr, "  %s\n", f.message.c_str());
  return 1;
}

}  // namespace ethead::tools
