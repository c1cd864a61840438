// ethead: the command-line front end. `ethead <command> --help` for details.
#include <c10/util/Exception.h>

#include <cstdio>
#include <cstring>
#include <new>
#include <string>

#include "commands.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/version.h"

namespace {

struct Command {
  const char* name;
  const char* summary;
  int (*main)(int, char**);
};

// Only commands that work are listed here.
const Command kCommands[] = {
    {"info", "versions, BLAS, threads and CUDA devices of this build", ethead::tools::InfoMain},
    {"features", "log-Mel, F0, voicing and saliency of audio files (.npz)",
     ethead::tools::FeaturesMain},
    {"embed", "WavLM, emotion2vec or MASE features of audio files (.npz)",
     ethead::tools::EmbedMain},
    {"flame-synth", "write a synthetic FLAME model and regions (tests, demos)",
     ethead::tools::FlameSynthMain},
    {"export", "FLAME sequence -> vertices (.npy), meshes (.obj/.ply) or animated glTF (.glb)",
     ethead::tools::ExportMain},
    {"eval", "LVE, EVE, FDD, BA, FID_k of predicted vs ground-truth sequence folders",
     ethead::tools::EvalMain},
    {"prep", "prep 3d: speech features of 3D clips; prep av: the audio-visual cache of videos",
     ethead::tools::PrepMain},
    {"train", "train the face and head diffusion generators", ethead::tools::TrainMain},
    {"pretrain", "pre-train MASE (audio-visual self-distillation) on a `prep av` cache",
     ethead::tools::PretrainMain},
    {"train-latent", "train the speech-motion latent space (E_fm, E_hm) against a MASE export",
     ethead::tools::TrainLatentMain},
    {"export-encoder", "the teacher's speech encoder of a `pretrain` run (safetensors + config)",
     ethead::tools::ExportEncoderMain},
    {"infer", "audio files or folders -> FLAME sequences (.npz), meshes, previews",
     ethead::tools::InferMain},
    {"stream", "speech on standard input -> FLAME frames on standard output, window by window",
     ethead::tools::StreamMain},
    {"bench", "frames per second of the samplers and the speech features (JSON)",
     ethead::tools::BenchMain},
    {"synth", "synthetic corpus: espeak-ng speech + FLAME motion (RAVDESS names)",
     ethead::tools::SynthMain},
    {"masks", "MASE's emotion-aware audio masks of a clip, drawn N times (.npz)",
     ethead::tools::MasksMain},
    {"import", "face-tracker fits (SMIRK, EMOCA) of RAVDESS/MEAD/HDTF -> training clips",
     ethead::tools::ImportMain},
    {"split", "the paper's train/val/test sets (RAVDESS, out of domain) as link trees",
     ethead::tools::SplitMain},
    {"ablate", "the paper's ablation tables (ab1, scaleup): pre-train, train, evaluate each row",
     ethead::tools::AblateMain},
    {"view", "FLAME sequence or .glb -> self-contained HTML page playing it with its audio",
     ethead::tools::ViewMain},
#ifdef ETHEAD_WITH_RENDER
    {"render", "FLAME sequence -> shaded preview video (.mp4), audio muxed",
     ethead::tools::RenderMain},
#endif
};

void PrintUsage(FILE* out) {
  std::fprintf(out,
               "usage: ethead <command> [options]\n\n"
               "Speech-driven 3D facial animation and head motion (ETHead).\n\n"
               "commands:\n");
  for (const auto& c : kCommands) std::fprintf(out, "  %-12s %s\n", c.name, c.summary);
  std::fprintf(out,
               "\n`ethead <command> --help` describes a command's options.\n"
               "Common options: --log-level LEVEL, --quiet, --help; --version.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    PrintUsage(stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    PrintUsage(stdout);
    return 0;
  }
  if (cmd == "--version") {
    std::printf("ethead %s\n", ETHEAD_VERSION);
    return 0;
  }
  for (const auto& c : kCommands) {
    if (cmd != c.name) continue;
    try {
      ethead::InitLogging();
      return c.main(argc - 2, argv + 2);
    } catch (const std::bad_alloc&) {
      std::fprintf(stderr,
                   "ethead %s: error: out of memory: a size declared by an input or an option "
                   "is too large for this machine (limits: docs/reliability.md)\n",
                   c.name);
      return 1;
    } catch (const c10::Error& e) {  // LibTorch: its message without the C++ stack trace
      std::fprintf(stderr, "ethead %s: error: %s\n", c.name, e.what_without_backtrace());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "ethead %s: error: %s\n", c.name, e.what());
      return 1;
    }
  }
  std::fprintf(stderr, "ethead: unknown command '%s'\n\n", cmd.c_str());
  PrintUsage(stderr);
  return 2;
}
