// ethead embed: WavLM, emotion2vec or MASE features of one audio file or of
// every audio file in a folder tree, written as .npz.
#include <filesystem>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/audio/features.h"
#include "ethead/core/args.h"
#include "ethead/core/jobs.h"
#include "ethead/io/npy.h"
#include "ethead/io/output_policy.h"
#include "ethead/model/speech_features.h"
#include "ethead/pipeline/speech_embedder.h"

namespace ethead::tools {

int EmbedMain(int argc, char** argv) {
  backbones::EmbedOptions o;
  std::string input, output;
  ArgParser args("ethead embed",
                 "embed --model wavlm|emotion2vec|mase --weights <file.safetensors> "
                 "--input <file|folder> --output <file.npz|folder> [--layer N|all] [--fps N] "
                 "[--device auto|cpu|cuda[:N]]",
                 "Runs a speech backbone on audio (decoded and resampled to 16 kHz mono) and "
                 "writes an .npz with features (frames, C), or (layers + 1, frames, C) for "
                 "--layer all, frame_rate and num_samples (emotion2vec: also utterance (C)). "
                 "Without --fps the model's 50 Hz frames are kept: floor((samples - 400) / 320) "
                 "+ 1 of them; with --fps N, round(duration * N) frames by linear interpolation. "
                 "The config is found beside the weights (config.json, or config.yaml for "
                 "emotion2vec). MASE (an `ethead export-encoder` folder): features (frames, C) "
                 "at 25 fps, round(duration * 25) frames (or --fps N by linear interpolation), "
                 "and utterance (C), its pooled clip vector. A folder is processed recursively "
                 "into a mirrored folder.");
  args.AddString("model", &o.model, "wavlm | emotion2vec | mase", /*required=*/true);
  args.AddString("weights", &o.weights, ".safetensors (scripts/convert_weights.py)", true);
  args.AddString("config", &o.config, "config file, when not beside the weights");
  args.AddString("input", &input, "audio file or folder", /*required=*/true);
  args.AddString("output", &output, ".npz file (or folder) for a file; folder for a folder", true);
  args.AddString("layer", &o.layer, "last (default) | all | hidden-state index (0 = input)");
  args.AddDouble("fps", &o.fps, "resample to this frame rate (e.g. 25); default: 50 Hz frames");
  args.AddString("device", &o.device, "auto (default) | cpu | cuda[:N]");
  args.SetEpilog(
      "examples:\n"
      "  ethead embed --model wavlm --weights wavlm-base-plus/model.safetensors \\\n"
      "      --input speech.wav --output speech_wavlm.npz --fps 25\n"
      "  ethead embed --model emotion2vec --weights e2v/model.safetensors --input corpus/ \\\n"
      "      --output e2v_feats/ --layer all\n"
      "  ethead embed --model mase --weights mase/model.safetensors --input speech.wav \\\n"
      "      --output speech_mase.npz\n");
  if (!args.Parse(argc, argv)) return 0;

  const pipeline::SpeechEmbedder embedder(o);
  const auto jobs = audio::PlanAudioJobs(input, output);
  JobRunner runner("ethead embed", static_cast<int64_t>(jobs.size()));
  const std::string folder = io::OutputFolderOf(input, output);
  for (const auto& job : jobs)
    runner.Run(job, [&] {
      const std::vector<float> signal = model::LoadUtterance(job.input);
      const io::TensorMap result = embedder.Embed(signal);
      if (!folder.empty()) io::ClaimOutputFolder(folder, "ethead embed");
      const auto parent = std::filesystem::path(job.output).parent_path();
      if (!parent.empty()) std::filesystem::create_directories(parent);
      io::WriteNpz(job.output, result);
    });
  return runner.Finish(output);
}

}  // namespace ethead::tools
