// ethead synth: writes the synthetic corpus (espeak-ng speech, FLAME motion
// derived from it; docs/synthetic-corpus.md).
#include <ATen/Parallel.h>

#include <cstdio>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#ifdef ETHEAD_WITH_ESPEAK
#include "ethead/synth/synthetic_corpus.h"
#endif
#ifdef ETHEAD_WITH_RENDER
#include "ethead/flame/flame_model.h"
#include "ethead/flame/synthetic.h"
#include "ethead/render/preview.h"
#endif

namespace ethead::tools {

int SynthMain(int argc, char** argv) {
  std::string output;
  ArgParser args("ethead synth",
                 "ethead synth --output <folder> [--speakers K] [--sentences S] [--seed N] "
                 "[--video]",
                 "Generates the synthetic corpus: K espeak-ng speakers saying sentences in "
                 "RAVDESS's eight emotions and two intensities (60 clips per speaker, named "
                 "03-01-EE-II-SS-RR-AA), with 25 fps FLAME motion derived from the phonemes "
                 "(lips, jaw), the emotion and F0 (brows, head). The same seed gives "
                 "byte-identical files. See docs/synthetic-corpus.md.");
  args.AddString("output", &output, "corpus folder (replaced if it holds an earlier corpus)", true);
#ifdef ETHEAD_WITH_ESPEAK
  ConfigArgs<synth::SyntheticCorpusConfig> cfg(args, "corpus config JSON (the keys below)");
  cfg.Option("speakers", "speakers", "speakers (RAVDESS actors 01..K), 1..24");
  cfg.Option("sentences", "sentences", "sentences in the text pool, 2..24");
  cfg.Option("seed", "seed", "seed");
  cfg.Flag("video", "video", true, "also render videos/<clip>.mp4 (needs the renderer)");
  cfg.Option("video-size", "video_size", "video pixels (square)");
#endif
  args.SetEpilog(
      "examples:\n"
      "  ethead synth --output data/synth\n"
      "  ethead synth --output data/synth-big --speakers 8 --sentences 12 --seed 1 --video\n");
  if (!args.Parse(argc, argv)) return 0;
#ifndef ETHEAD_WITH_ESPEAK
  ETHEAD_FAIL(
      "this build has no synthetic corpus generator: libespeak-ng was not found at configure "
      "time (Debian: apt-get install libespeak-ng-dev, then reconfigure)");
#else
  synth::SyntheticCorpusConfig config = cfg.Resolve();
  config.threads = at::get_num_threads();  // the common --threads option
  const bool video = config.video;
  const int64_t video_size = config.video_size;
  synth::ClipVideoWriter writer;
#ifdef ETHEAD_WITH_RENDER
  flame::FlameModel model;
  if (video) {
    model = flame::FlameModel::FromArrays(flame::MakeSyntheticFlame(0).model, "synthetic FLAME");
    writer = [&model, video_size](const flame::FlameSequence& seq, const std::string& wav,
                                  const std::string& mp4) {
      render::PreviewOptions opts;
      opts.size = static_cast<int>(video_size);
      opts.fps = seq.fps;
      opts.audio = wav;
      opts.occlusion_reference = model.v_template();
      render::WritePreviewVideo(mp4, flame::SequenceVertices(model, seq, false), model.faces(),
                                opts);
    };
  }
#else
  (void)video_size;
  ETHEAD_CHECK(!video,
               "--video needs the preview renderer, which this build lacks (configure with "
               "EGL, OpenGL and OpenCV: -DETHEAD_WITH_RENDER=ON)");
#endif
  const synth::CorpusSummary s = synth::WriteSyntheticCorpus(output, config, writer);
  std::printf("wrote %s: %lld clips, %.1f s of audio, in %.1f s\n", output.c_str(),
              static_cast<long long>(s.clips), s.audio_seconds, s.elapsed_seconds);
#endif
  return 0;
}

}  // namespace ethead::tools
