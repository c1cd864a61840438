// ethead flame-synth: writes the synthetic FLAME model (same layout as the
// licensed FLAME 2020) and its vertex regions for tests and the demo.
#include <cstdio>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/output_policy.h"

namespace ethead::tools {

int FlameSynthMain(int argc, char** argv) {
  std::string output;
  int64_t seed = 0;
  ArgParser args("ethead flame-synth", "ethead flame-synth --output <folder> [--seed N]",
                 "Writes <folder>/model.npz (v_template, shapedirs, posedirs, J_regressor, "
                 "weights, kintree_table, f with the official FLAME 2020 shapes) and "
                 "<folder>/regions.npz (lips, eye_region, forehead, nose, ...) of a synthetic "
                 "head, for tests and demos where the licensed model is not available.");
  args.AddString("output", &output, "folder to write model.npz and regions.npz into", true);
  args.AddInt("seed", &seed, "seed of the random blend shapes (default 0)");
  args.SetEpilog("example:\n  ethead flame-synth --output data/flame-synth\n");
  if (!args.Parse(argc, argv)) return 0;
  // Never over a real model.npz: only a new, empty or earlier flame-synth folder.
  io::ClaimOutputFolder(output, "ethead flame-synth");
  flame::WriteSyntheticFlame(output, static_cast<uint64_t>(seed));
  std::printf("wrote %s/model.npz and %s/regions.npz\n", output.c_str(), output.c_str());
  return 0;
}

}  // namespace ethead::tools
