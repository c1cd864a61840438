// ethead export: FLAME parameter sequence -> meshes (.npy, .obj or .ply).
#include <cstdio>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/mesh_export.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/output_policy.h"

namespace ethead::tools {

int ExportMain(int argc, char** argv) {
  std::string flame_path, input, output, format, device = "cpu";
  bool zero_pose = false;
  int64_t chunk = 64;
  ArgParser args("ethead export",
                 "ethead export --flame model.npz --input seq.npz --output <out.npy | folder> "
                 "[--format npy|obj|ply] [--zero-pose]",
                 "Skins every frame of a FLAME sequence (exp [T,50], jaw [T,3], neck [T,3], "
                 "shape [100], fps) and writes the vertices in metres: one float32 .npy of "
                 "shape [T,5023,3], or a folder with one .obj or .ply per frame.");
  args.AddString("flame", &flame_path, "FLAME model .npz (tools/convert_flame.py)", true);
  args.AddString("input", &input, "sequence .npz", true);
  args.AddString("output", &output, "an .npy file, or a folder for obj/ply", true);
  args.AddString("format", &format,
                 "npy, obj or ply (default: npy when --output ends in .npy, else obj)");
  args.AddFlag("zero-pose", &zero_pose, "zero the head rotation (neck), keep the jaw");
  args.AddString("device", &device, "auto, cpu or cuda[:N] (default cpu)");
  args.AddInt("chunk", &chunk, "frames skinned at once (default 64: fits the CPU caches)");
  args.SetEpilog(
      "examples:\n"
      "  ethead export --flame model.npz --input clip.npz --output clip_vertices.npy\n"
      "  ethead export --flame model.npz --input clip.npz --output clip_ply --format ply\n");
  if (!args.Parse(argc, argv)) return 0;
  ETHEAD_CHECK(chunk >= 1 && chunk <= 4096, "--chunk ", chunk, " frames is outside [1, 4096]");
  const bool is_npy = output.size() > 4 && output.compare(output.size() - 4, 4, ".npy") == 0;
  if (format.empty()) format = is_npy ? "npy" : "obj";
  const flame::MeshFormat fmt = flame::ParseMeshFormat(format);
  ETHEAD_CHECK(fmt != flame::MeshFormat::kNpy || is_npy,
               "--format npy needs an --output ending "
               "in .npy, got '",
               output, "'");
  // Outputs checked before any work: never an input, never someone else's
  // folder (docs/reliability.md).
  io::CheckNoAlias(output, {flame_path, input});
  if (fmt == flame::MeshFormat::kNpy) {
    io::CheckOutputFile(output);
  } else {
    io::CheckOutputFolder(output);
  }
  const flame::FlameModel model = flame::FlameModel::Load(flame_path).To(ParseDevice(device));
  const flame::FlameSequence seq = flame::ReadFlameSequence(input);
  flame::ExportSequenceMeshes(model, seq, zero_pose, chunk, output, fmt);
  std::printf("wrote %lld frames of %lld vertices to %s (%s)\n",
              static_cast<long long>(seq.frames()), static_cast<long long>(model.num_vertices()),
              output.c_str(), format.c_str());
  return 0;
}

}  // namespace ethead::tools
