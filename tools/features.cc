// ethead features: log-Mel spectrogram, F0, voicing and saliency of one audio
// file or of every audio file in a folder tree, written as .npz.
#include "ethead/audio/features.h"

#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/jobs.h"
#include "ethead/io/output_policy.h"

namespace ethead::tools {

int FeaturesMain(int argc, char** argv) {
  std::string input, output;
  ArgParser args("ethead features",
                 "features --input <file|folder> --output <file.npz|folder> "
                 "[--config file.json] [--set key=value]...",
                 "Decodes audio (any format libsndfile reads), resamples it to mono at "
                 "mel.sample_rate and writes an .npz with mel (frames, n_mels), f0, voicing and "
                 "saliency (frames,) and frame_rate. A folder is processed recursively into a "
                 "mirrored folder of .npz files; files that fail are reported and skipped.");
  args.AddString("input", &input, "speech file (audio or video) or folder", /*required=*/true);
  args.AddString("output", &output, ".npz file (or folder) for a file; folder for a folder",
                 /*required=*/true);
  ConfigArgs<audio::FeatureConfig> cfg(
      args, "JSON whose mel / f0 / saliency objects override configs/features.json");
  args.SetEpilog(
      "examples:\n"
      "  ethead features --input speech.wav --output speech.npz\n"
      "  ethead features --input corpus/ --output feats/ --config configs/features.json\n"
      "  ethead features --input a.flac --output a.npz --set f0.max_hz=400\n");
  if (!args.Parse(argc, argv)) return 0;

  const audio::FeatureExtractor extractor(cfg.Resolve());
  const auto jobs = audio::PlanAudioJobs(input, output);
  JobRunner runner("ethead features", static_cast<int64_t>(jobs.size()));
  const std::string folder = io::OutputFolderOf(input, output);
  for (const auto& job : jobs)
    runner.Run(job, [&] {
      const audio::Features f = extractor.ComputeFile(job.input);
      if (!folder.empty()) io::ClaimOutputFolder(folder, "ethead features");
      audio::WriteFeaturesNpz(job.output, f);
    });
  return runner.Finish(output);
}

}  // namespace ethead::tools
