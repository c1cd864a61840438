// Speech in, FLAME sequence out, through the installed library:
//   generate <checkpoint or run folder> <audio file> <output .npz>
#include <cstdio>
#include <exception>

#include "ethead/flame/sequence.h"
#include "ethead/pipeline/talking_head.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s <checkpoint> <audio file> <output .npz>\n", argv[0]);
    return 2;
  }
  try {
    ethead::pipeline::InferenceOptions options;
    options.device = "cpu";
    options.sampler.kind = "ddim";  // 10 steps; the paper's sampler is the default "ddpm"
    options.sampler.sampling_steps = 10;
    ethead::pipeline::TalkingHead head(argv[1], options);
    const ethead::pipeline::InferenceResult result = head.GenerateFile(argv[2]);
    ethead::flame::WriteFlameSequence(argv[3], result.sequence);
    std::printf("%lld frames at %g fps -> %s\n", static_cast<long long>(result.sequence.frames()),
                result.sequence.fps, argv[3]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
