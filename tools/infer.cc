// ethead infer: speech files or folders -> FLAME sequences with a trained model.
#include <filesystem>
#include <string>

#include "commands.h"
#include "ethead/audio/features.h"
#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#include "ethead/core/jobs.h"
#include "ethead/io/output_policy.h"
#include "ethead/pipeline/file_batches.h"
#include "ethead/pipeline/talking_head.h"
#include "ethead/train/distributed.h"
#include "inference_flags.h"
#ifdef ETHEAD_WITH_RENDER
#include "ethead/render/preview.h"
#endif

namespace ethead::tools {
namespace fs = std::filesystem;

int InferMain(int argc, char** argv) {
  std::string checkpoint, input, output, meshes;
  bool render = false, distributed = false;
  ArgParser args(
      "ethead infer",
      "infer --checkpoint <run folder> --input <file|folder> --output <folder> [options]",
      "Generates one FLAME sequence per speech file (<name>.npz with exp (T, 50), jaw (T, 3), "
      "neck (T, 3) axis-angle, shape (100), fps; T = round(duration x 25)), mirroring a "
      "folder's layout. Speech files: what libsndfile reads (WAV, FLAC, OGG, MP3, ...), and "
      "M4A/AAC and the sound of video (.mp4, .mov, .mkv, ...) through the ffmpeg program. The "
      "subject's shape comes from a <name>.npz beside the audio when "
      "there is one, else the mean head. The paper samples with DDPM over all 500 steps; "
      "--sampler ddim --steps 50 is ~10x faster. A file that fails is reported and skipped; "
      "the exit code is 1 when any failed. With --distributed, one process per device as "
      "torchrun starts them: the batches of files are shared out over the processes, each "
      "file generated as one process generates it. Options in [] set the config key named "
      "there (pipeline::InferenceOptions; --config and --set set any key).");
  args.AddString("checkpoint", &checkpoint, "run folder or checkpoint folder", true);
  args.AddString("input", &input, "speech file (audio or video) or folder", true);
  args.AddString("output", &output, "output folder", true);
  ConfigArgs<pipeline::InferenceOptions> cfg(args);
  cfg.Option("batch", "batch", "utterances sampled together");
  AddSamplerFlags(cfg, "file i of a batch of files uses seed + i");
  cfg.Flag("vertices", "vertices", true, "also store vertices (T, 5023, 3) in each .npz");
  args.AddFlag("distributed", &distributed,
               "share the batches out over processes started by torchrun (RANK, WORLD_SIZE, "
               "LOCAL_RANK); one device each");
  args.AddString("meshes", &meshes, "also write <name>/frame_NNNNNN.obj|.ply per clip");
  args.AddFlag("render", &render, "also write a preview video <name>.mp4 (audio muxed)");
  args.SetEpilog(
      "examples:\n"
      "  ethead infer --checkpoint runs/tiny --input speech.wav --output out/\n"
      "  ethead infer --checkpoint runs/paper --input test_wavs/ --output pred/ --batch 64 \\\n"
      "      --sampler ddim --steps 50 --device cuda\n");
  if (!args.Parse(argc, argv)) return 0;
  pipeline::InferenceOptions o = cfg.Resolve();
  train::DistributedEnv env;  // one process unless --distributed
  if (distributed) {
    env = train::DistributedEnv::FromEnvironment();
    o.device = train::Distributed::ProcessDevice(o.device, env).str();
  }
  const bool store_vertices = o.vertices;
  o.vertices = o.vertices || !meshes.empty() || render;  // meshes and previews need them
#ifndef ETHEAD_WITH_RENDER
  ETHEAD_CHECK(!render, "--render: this build has no renderer (ETHEAD_WITH_RENDER off)");
#endif
  const auto mesh_format =
      meshes.empty() ? flame::MeshFormat::kNpy : flame::ParseMeshFormat(meshes);
  ETHEAD_CHECK(meshes.empty() || mesh_format == flame::MeshFormat::kObj ||
                   mesh_format == flame::MeshFormat::kPly,
               "--meshes: obj or ply, got '", meshes, "'");

  // The output folder is checked before any work: never the input's folder
  // (the ground-truth <clip>.npz shapes sit there), never someone else's.
  io::CheckNoAlias(output, {input, checkpoint});
  io::CheckOutputFolder(output);
  pipeline::TalkingHead head(checkpoint, o);
  const auto jobs = audio::PlanAudioJobs(input, fs::is_directory(input) ? output : output + "/");
  // Every output checked before any work: a refused --meshes folder or video
  // fails the run before a sequence is written.
  for (const FileJob& job : jobs) {
    const std::string stem = fs::path(job.output).replace_extension().string();
    if (!meshes.empty()) io::CheckOutputFolder(stem);
    if (render) io::CheckOutputFile(stem + ".mp4");
  }
  // Batch b is process b mod world's: the same batches, seeds and bytes as one process.
  const auto batches = pipeline::ShardBatches(jobs.size(), o.batch, env.rank, env.world);
  JobRunner runner("ethead infer", pipeline::FilesIn(batches));
  bool claimed = false;
  const int64_t frames = pipeline::GenerateFiles(
      head, jobs, batches, runner, [&](const FileJob& job, const pipeline::InferenceResult& r) {
        if (!claimed) io::ClaimOutputFolder(output, "ethead infer");
        claimed = true;
        const fs::path out = job.output;
        if (out.has_parent_path()) fs::create_directories(out.parent_path());
        flame::WriteFlameSequence(out.string(), r.sequence,
                                  store_vertices ? r.vertices : at::Tensor());
        const std::string stem = fs::path(out).replace_extension().string();
        if (!meshes.empty())
          flame::ExportMeshes(r.vertices, head.flame_model().faces(), stem, mesh_format);
#ifdef ETHEAD_WITH_RENDER
        if (render) {
          render::PreviewOptions po;
          po.fps = r.sequence.fps;
          po.audio = job.input;
          po.occlusion_reference = head.flame_model().v_template();
          render::WritePreviewVideo(stem + ".mp4", r.vertices, head.flame_model().faces(), po);
        }
#endif
      });
  return runner.Finish(output, " (" + std::to_string(frames) + " frames at 25 fps)");
}

}  // namespace ethead::tools
