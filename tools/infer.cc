// ethead infer: WAV files or folders -> FLAME sequences with a trained model.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/audio/decode.h"
#include "ethead/audio/features.h"
#include "ethead/core/args.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/io/npy.h"
#include "ethead/pipeline/talking_head.h"
#ifdef ETHEAD_WITH_RENDER
#include "ethead/render/preview.h"
#endif

namespace ethead::tools {
namespace fs = std::filesystem;

namespace {

// The subject's shape from a ground-truth sequence beside the audio
// (<clip>.npz with `shape`), as the field evaluates held-out clips with the
// test subject's template; zero (the mean head) otherwise.
at::Tensor ShapeBeside(const std::string& audio_path) {
  fs::path p = audio_path;
  p.replace_extension(".npz");
  if (!fs::exists(p)) return {};
  try {
    const io::TensorMap m = io::ReadNpz(p.string());
    auto it = m.find("shape");
    if (it != m.end() && it->second.numel() == flame::kNumShape) return it->second;
  } catch (const Error& e) {
    spdlog::warn("'{}': not used for the shape: {}", p.string(), e.what());
  }
  return {};
}

}  // namespace

int InferMain(int argc, char** argv) {
  std::string checkpoint, input, output, sampler = "ddpm", meshes;
  int64_t steps = 0, seed = 0, batch = 16;
  bool vertices = false, render = false, bf16 = false, no_graphs = false, host_noise = false;
  pipeline::InferenceOptions o;
  ArgParser args(
      "ethead infer",
      "infer --checkpoint <run folder> --input <file|folder> --output <folder> "
      "[--device auto|cpu|cuda[:N]] [--batch N] [--sampler ddpm|ddim] [--steps N] [--eta X] "
      "[--border-blend N] [--seed N] "
      "[--bf16] [--no-cuda-graphs] [--host-noise] [--vertices] [--meshes obj|ply] [--render]",
      "Generates one FLAME sequence per audio file (<name>.npz with exp (T, 50), jaw (T, 3), "
      "neck (T, 3) axis-angle, shape (100), fps; T = round(duration x 25)), mirroring a "
      "folder's layout. The subject's shape comes from a <name>.npz beside the audio when "
      "there is one, else the mean head. The paper samples with DDPM over all 500 steps; "
      "--sampler ddim --steps 50 is ~10x faster. A file that fails is reported and skipped; "
      "the exit code is 1 when any failed.");
  args.AddString("checkpoint", &checkpoint, "run folder or checkpoint folder", true);
  args.AddString("input", &input, "audio file or folder", true);
  args.AddString("output", &output, "output folder", true);
  args.AddString("device", &o.device, "auto (default) | cpu | cuda[:N]");
  args.AddInt("batch", &batch, "utterances sampled together (default 16)");
  args.AddString("sampler", &sampler, "ddpm (default, all steps) | ddim");
  args.AddInt("steps", &steps, "DDIM steps (default: all)");
  args.AddDouble("eta", &o.sampler.eta,
                 "DDIM stochasticity: 0 (default) deterministic, 1 DDPM-like");
  args.AddInt("border-blend", &o.sampler.border_blend,
              "blend each window's first N frames onto the frames it continues (default 4; 0: "
              "off, the paper's sampler)");
  args.AddInt("seed", &seed, "noise seed (utterance i of a run uses seed + i)");
  args.AddFlag("bf16", &bf16, "run the denoisers in bfloat16 on CUDA");
  args.AddFlag("no-cuda-graphs", &no_graphs, "run the denoiser eagerly on CUDA (no graphs)");
  args.AddFlag("host-noise", &host_noise,
               "draw the noise on the CPU: a seed gives the same noise on every device");
  args.AddFlag("vertices", &vertices, "also store vertices (T, 5023, 3) in each .npz");
  args.AddString("meshes", &meshes, "also write <name>/frame_NNNNNN.obj|.ply per clip");
  args.AddFlag("render", &render, "also write a preview video <name>.mp4 (audio muxed)");
  args.SetEpilog(
      "examples:\n"
      "  ethead infer --checkpoint runs/tiny --input speech.wav --output out/\n"
      "  ethead infer --checkpoint runs/paper --input test_wavs/ --output pred/ --batch 64 \\\n"
      "      --sampler ddim --steps 50 --device cuda\n");
  if (!args.Parse(argc, argv)) return 0;
  o.sampler.kind = sampler;
  o.sampler.steps = steps;
  o.seed = static_cast<uint64_t>(seed);
  o.batch = batch;
  o.precision = bf16 ? "bf16" : "fp32";
  o.cuda_graphs = !no_graphs;
  o.host_noise = host_noise;
  o.vertices = vertices || !meshes.empty() || render;
#ifndef ETHEAD_WITH_RENDER
  ETHEAD_CHECK(!render, "--render: this build has no renderer (ETHEAD_WITH_RENDER off)");
#endif
  const auto mesh_format =
      meshes.empty() ? flame::MeshFormat::kNpy : flame::ParseMeshFormat(meshes);
  ETHEAD_CHECK(meshes.empty() || mesh_format != flame::MeshFormat::kNpy,
               "--meshes: obj or ply, got '", meshes, "'");

  pipeline::TalkingHead head(checkpoint, o);
  const bool folder_input = fs::is_directory(input);
  if (!folder_input) ETHEAD_CHECK(fs::exists(input), "input '", input, "' does not exist");
  const auto jobs = audio::PlanAudioJobs(input, folder_input ? output : output + "/");
  ETHEAD_CHECK(!jobs.empty(), "no audio file in '", input, "'");
  std::vector<std::string> failures;
  Progress progress("infer", static_cast<int64_t>(jobs.size()), "files");
  int64_t frames = 0;
  for (size_t j0 = 0; j0 < jobs.size(); j0 += batch) {
    const size_t j1 = std::min(jobs.size(), j0 + static_cast<size_t>(batch));
    std::vector<pipeline::Utterance> utts;
    std::vector<size_t> index;
    for (size_t j = j0; j < j1; ++j) {
      try {
        pipeline::Utterance u;
        WithContext("'" + jobs[j].input + "'", [&] {
          u.samples = audio::LoadAudio(jobs[j].input, 16000);
          ETHEAD_CHECK(u.samples.size() >= 400, "too short (", u.samples.size(),
                       " samples at 16 kHz; at least 25 ms needed)");
        });
        u.shape = ShapeBeside(jobs[j].input);
        utts.push_back(std::move(u));
        index.push_back(j);
      } catch (const Error& e) {
        spdlog::warn("skipped: {}", e.what());
        failures.push_back(e.what());
        progress.Advance();
      }
    }
    if (utts.empty()) continue;
    std::vector<pipeline::InferenceResult> results = head.GenerateBatch(utts);
    for (size_t k = 0; k < results.size(); ++k) {
      const auto& job = jobs[index[k]];
      try {
        WithContext("'" + job.input + "'", [&] {
          const auto& r = results[k];
          const fs::path out = job.output;
          if (out.has_parent_path()) fs::create_directories(out.parent_path());
          io::TensorMap m{{"exp", r.sequence.exp},
                          {"jaw", r.sequence.jaw},
                          {"neck", r.sequence.neck},
                          {"shape", r.sequence.shape},
                          {"fps", at::scalar_tensor(r.sequence.fps, at::kDouble)}};
          if (vertices) m["vertices"] = r.vertices.to(at::kFloat);
          io::WriteNpz(out.string(), m);
          frames += r.sequence.frames();
          fs::path stem = out;
          stem.replace_extension();
          if (!meshes.empty())
            flame::ExportMeshes(r.vertices, head.flame_model().faces(), stem.string(), mesh_format);
#ifdef ETHEAD_WITH_RENDER
          if (render) {
            render::PreviewOptions po;
            po.fps = r.sequence.fps;
            po.audio = job.input;
            po.occlusion_reference = head.flame_model().v_template();
            render::WritePreviewVideo(stem.string() + ".mp4", r.vertices,
                                      head.flame_model().faces(), po);
          }
#endif
        });
      } catch (const Error& e) {
        spdlog::warn("failed: {}", e.what());
        failures.push_back(e.what());
      }
      progress.Advance();
    }
  }
  progress.Finish();
  std::printf("%zu of %zu file(s) -> '%s' (%lld frames at 25 fps)\n", jobs.size() - failures.size(),
              jobs.size(), output.c_str(), static_cast<long long>(frames));
  if (failures.empty()) return 0;
  std::fprintf(stderr, "ethead infer: %zu file(s) failed:\n", failures.size());
  for (const auto& f : failures) std::fprintf(stderr, "  %s\n", f.c_str());
  return 1;
}

}  // namespace ethead::tools
