// ethead export: FLAME parameter sequence -> meshes (.npy, .obj or .ply), a
// point cache (.pc2) or an animated glTF 2.0 file (.gltf / .glb, docs/gltf.md).
#include <cstdio>
#include <cstring>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/gltf_export.h"
#include "ethead/flame/mesh_export.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/output_policy.h"

namespace ethead::tools {

int ExportMain(int argc, char** argv) {
  std::string flame_path, input, output, format, device = "cpu";
  bool zero_pose = false;
  int64_t chunk = 64;
  ArgParser args("ethead export",
                 "ethead export --flame model.npz --input seq.npz --output <out.npy | folder | "
                 "out.pc2 | out.gltf | out.glb> [--format npy|obj|ply|pc2|gltf|glb] [--zero-pose]",
                 "Skins every frame of a FLAME sequence (exp [T,50], jaw [T,3], neck [T,3], "
                 "shape [100], fps) and writes the vertices in metres: one float32 .npy of "
                 "shape [T,5023,3], a folder with one .obj or .ply per frame, or a point "
                 "cache (.pc2: every frame's vertices for Blender's Mesh Cache modifier, "
                 "3ds Max and Maya, with any frame's .obj as the mesh); or writes "
                 "one glTF 2.0 file (.gltf or .glb) with the shaped mesh, the expression "
                 "basis and pose correctives as morph targets, a skin on FLAME's joints "
                 "and the sequence as an animation (docs/gltf.md).");
  args.AddString("flame", &flame_path, "FLAME model .npz (scripts/convert_flame.py)", true);
  args.AddString("input", &input, "sequence .npz", true);
  args.AddString("output", &output, "an .npy, .pc2, .gltf or .glb file, or a folder for obj/ply",
                 true);
  args.AddString("format", &format,
                 "npy, obj, ply, pc2, gltf or glb (default: from the --output extension .npy, "
                 ".pc2, .gltf or .glb, else obj)");
  args.AddFlag("zero-pose", &zero_pose, "zero the head rotation (neck), keep the jaw");
  args.AddString("device", &device, "auto, cpu or cuda[:N] (default cpu)");
  args.AddInt("chunk", &chunk, "frames skinned at once (default 64: fits the CPU caches)");
  args.SetEpilog(
      "examples:\n"
      "  ethead export --flame model.npz --input clip.npz --output clip_vertices.npy\n"
      "  ethead export --flame model.npz --input clip.npz --output clip_ply --format ply\n"
      "  ethead export --flame model.npz --input clip.npz --output clip.glb\n"
      "  ethead export --flame model.npz --input clip.npz --output clip.pc2\n");
  if (!args.Parse(argc, argv)) return 0;
  ETHEAD_CHECK(chunk >= 1 && chunk <= 4096, "--chunk ", chunk, " frames is outside [1, 4096]");
  auto ends_with = [&](const char* ext) {
    const size_t n = std::strlen(ext);
    return output.size() > n && output.compare(output.size() - n, n, ext) == 0;
  };
  const bool is_npy = ends_with(".npy");
  if (format.empty()) {
    format = is_npy               ? "npy"
             : ends_with(".pc2")  ? "pc2"
             : ends_with(".gltf") ? "gltf"
             : ends_with(".glb")  ? "glb"
                                  : "obj";
  }
  ETHEAD_CHECK(format == "npy" || format == "obj" || format == "ply" || format == "pc2" ||
                   format == "gltf" || format == "glb",
               "unknown --format '", format, "' (expected npy, obj, ply, pc2, gltf or glb)");
  const bool gltf = format == "gltf" || format == "glb";
  if (gltf) {
    ETHEAD_CHECK(ends_with(format == "gltf" ? ".gltf" : ".glb"), "--format ", format,
                 " needs an --output ending in .", format, ", got '", output, "'");
    const flame::GltfFormat gfmt = flame::ParseGltfFormat(format);
    io::CheckNoAlias(output, {flame_path, input});
    io::CheckOutputFile(output);
    const flame::FlameSequence seq = flame::ReadFlameSequence(input);
    const flame::FlameModel model = flame::FlameModel::Load(flame_path);
    const flame::GltfStats st = flame::WriteGltf(output, model, seq, gfmt, zero_pose);
    std::printf("wrote %s: %lld frames at %g fps, %lld vertices, %lld morph targets, %lld bytes\n",
                output.c_str(), static_cast<long long>(seq.frames()), seq.fps,
                static_cast<long long>(model.num_vertices()),
                static_cast<long long>(flame::kGltfMorphTargets), static_cast<long long>(st.bytes));
    return 0;
  }
  const flame::MeshFormat fmt = flame::ParseMeshFormat(format);
  ETHEAD_CHECK(fmt != flame::MeshFormat::kNpy || is_npy,
               "--format npy needs an --output ending "
               "in .npy, got '",
               output, "'");
  ETHEAD_CHECK(fmt != flame::MeshFormat::kPc2 || ends_with(".pc2"),
               "--format pc2 needs an --output ending in .pc2, got '", output, "'");
  // Outputs checked before any work: never an input, never someone else's
  // folder (docs/reliability.md).
  io::CheckNoAlias(output, {flame_path, input});
  if (fmt == flame::MeshFormat::kNpy || fmt == flame::MeshFormat::kPc2) {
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
