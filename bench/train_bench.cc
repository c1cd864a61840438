// Training speed of the talking-head generators for a run config (not a ctest):
// steps per second of `ethead train`'s own loop (train::Train) at the
// config's batch, with whatever the config turns on (MASE input enhancement,
// L_emo, fine-tuned backbones), on generated data.
//
//   train_bench --config configs/ethead.json [--set key=value ...] [--device cuda]
//               [--steps 20] [--clips 64] [--seconds 4] [--work DIR]
//               [--profile trace.json]
//
// The data are random (speed does not depend on it): --clips clips of
// --seconds s (a voiced tone with moving pitch and loudness, random FLAME
// motion). Where the config needs a MASE encoder and names none
// (model.features.mase_encoder ""), a randomly initialised one of
// --mase-config's "model" (configs/mase.json) is exported into the work
// folder; where it enables L_emo without a latent run, a random latent space
// of --latent-config's "model" (configs/latent.json) against that encoder.
// The run takes 2 x --steps steps and logs after each half; the figure is
// the second half's steps_per_s (the timed steps alone; the one checkpoint at
// the end is excluded, no validation). Where content "wavlm" or emotion
// "emotion2vec" names a weights file that does not exist, randomly initialised
// WavLM base-plus / emotion2vec base weights (the published architectures) are
// written into the work folder instead: speed does not depend on the weights,
// and the published ones are not on every machine. Prints JSON.
//
// --profile resumes the finished run for two more steps under PyTorch's
// Kineto profiler and writes their Chrome trace (bench/trace_summary.py
// summarises it); the trace also holds the resume's loading and the final
// checkpoint, on the CPU.
#include <ATen/ATen.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ethead/audio/write.h"
#include "ethead/backbones/emotion2vec.h"
#include "ethead/backbones/wavlm.h"
#include "ethead/core/args.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/core/random.h"
#include "ethead/core/system_info.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/safetensors.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/train/trainer.h"
#include "kineto_profile.h"

using namespace ethead;
namespace fs = std::filesystem;

namespace {

void WriteClips(const std::string& dir, int64_t n, double seconds) {
  auto gen = at::detail::createCPUGenerator(7);
  for (int64_t i = 0; i < n; ++i) {
    const fs::path folder = fs::path(dir) / ("Actor_" + std::to_string(1 + i % 4));
    fs::create_directories(folder);
    char name[64];
    std::snprintf(name, sizeof name, "03-01-%02d-01-01-%02d-%02d", static_cast<int>(1 + i % 8),
                  static_cast<int>(1 + i / 8 % 2), static_cast<int>(1 + i % 4));
    const auto samples = static_cast<int64_t>(seconds * 16000);
    std::vector<float> audio(samples);
    double phase = 0;
    for (int64_t k = 0; k < samples; ++k) {
      const double t = k / 16000.0;
      phase += 2 * M_PI * (120 + 30 * std::sin(2 * M_PI * 0.7 * t + i)) / 16000.0;
      audio[k] =
          static_cast<float>(0.3 * (0.5 + 0.5 * std::sin(2 * M_PI * 3 * t)) * std::sin(phase));
    }
    audio::WriteWav16((folder / (std::string(name) + ".wav")).string(), audio, 16000);
    const int64_t frames = std::llround(seconds * 25);
    flame::FlameSequence s;
    s.exp = at::randn({frames, 50}, gen) * 0.5;
    s.jaw = at::randn({frames, 3}, gen) * 0.05;
    s.neck = at::randn({frames, 3}, gen) * 0.05;
    s.shape = at::randn({100}, gen) * 0.5;
    flame::WriteFlameSequence((folder / (std::string(name) + ".npz")).string(), s);
  }
}

// A module's parameters and buffers under their own names (which are the
// published checkpoints' names: backbones::LoadInto matches them one to one).
void SaveRandomBackbone(torch::nn::Module& m, const std::string& path, const Json& config) {
  io::TensorMap t;
  for (const auto& p : m.named_parameters(true)) t[p.key()] = p.value().detach();
  for (const auto& b : m.named_buffers(true))
    if (b.key() != "alibi_slopes") t[b.key()] = b.value();
  io::SaveSafeTensors(path, t);
  std::ofstream(fs::path(path).replace_extension(".json")) << config.dump(1);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string file, device, work, profile, mase_config = "configs/mase.json",
                                             latent_config = "configs/latent.json";
    std::vector<std::string> sets;
    int64_t steps = 20, clips = 64;
    double seconds = 4.0;
    ArgParser args("train_bench",
                   "--config <run config> [--set k=v ...] [--device cuda] [--steps 20] "
                   "[--clips 64] [--seconds 4] [--work DIR] [--profile trace.json]",
                   "Training steps per second of the generators for a run config (JSON).");
    args.AddString("config", &file, "run configuration (configs/ethead.json)", /*required=*/true);
    args.AddCallback("set", "KEY=VALUE", "override one config key (repeatable)",
                     [&](const std::string& v) { sets.push_back(v); });
    args.AddString("device", &device, "override train.device");
    args.AddInt("steps", &steps, "timed steps, after as many untimed ones (default 20)");
    args.AddInt("clips", &clips, "generated clips (default 64)");
    args.AddDouble("seconds", &seconds, "seconds per clip (default 4)");
    args.AddString("work", &work, "scratch folder (default: a new one under /tmp; kept)");
    args.AddString("mase-config", &mase_config,
                   "a random MASE encoder's config (configs/mase.json)");
    args.AddString("latent-config", &latent_config,
                   "a random latent space's config (configs/latent.json)");
    args.AddString("profile", &profile,
                   "after the timed run, write a Chrome trace of two more steps to this file");
    if (!args.Parse(argc - 1, argv + 1)) return 0;
    ETHEAD_CHECK(steps >= 1 && clips >= 1 && seconds >= 2.0,
                 "--steps and --clips >= 1, --seconds >= 2");
    const int64_t warmup = steps;
    if (work.empty()) {
      char tmpl[] = "/tmp/ethead-train-bench-XXXXXX";
      ETHEAD_CHECK(mkdtemp(tmpl) != nullptr, "cannot make a scratch folder under /tmp");
      work = tmpl;
    }
    ETHEAD_CHECK(!fs::exists(work + "/run"), "--work '", work, "' already holds a run");
    fs::create_directories(work);
    // The config as the user wrote it, before validation: where it needs a
    // MASE encoder or a latent run and names none, random ones are made here.
    Json j = ToJson(train::RunConfig{});
    MergeJson(j, LoadJsonFile(file), "'" + file + "'");
    for (const auto& s : sets) ApplyOverride(j, s);
    Json made = Json::object();
    const std::string mase_dir = work + "/mase", latent_dir = work + "/latent";
    auto& f = j["model"]["features"];
    const bool l_emo = j["output_supervision"]["lambda_emo"].get<double>() > 0;
    if (f["mase_encoder"].get<std::string>().empty() &&
        (f["enhancement"] == "mase" || f["emotion"] == "mase" || l_emo)) {
      const mase::MaseConfig mc = mase::LoadMaseModelConfig(mase_config);
      SeedEverything(1);
      mase::SpeechEncoder(mc).Save(mase_dir);
      f["mase_encoder"] = mase_dir;
      made["mase"] = {{"random_encoder", mase_config}, {"width", mc.width}};
    }
    if (f["content"] == "wavlm" && !fs::exists(f["wavlm_weights"].get<std::string>())) {
      SeedEverything(3);
      backbones::WavLM m(backbones::WavLMConfig::BasePlus());
      f["wavlm_weights"] = work + "/wavlm_base_plus.safetensors";
      SaveRandomBackbone(*m, f["wavlm_weights"], {{"model_type", "wavlm"}});
      made["wavlm"] = "random, base-plus architecture";
    }
    if (f["emotion"] == "emotion2vec" && !fs::exists(f["emotion2vec_weights"].get<std::string>())) {
      SeedEverything(4);
      backbones::Emotion2vec m(backbones::Emotion2vecConfig::Base());
      f["emotion2vec_weights"] = work + "/emotion2vec_base.safetensors";
      SaveRandomBackbone(
          *m, f["emotion2vec_weights"],
          {{"model_type", "emotion2vec"}, {"modalities", {{"audio", Json::object()}}}});
      made["emotion2vec"] = "random, base architecture";
    }
    if (l_emo && j["output_supervision"]["latent"].get<std::string>().empty()) {
      const Json lj = LoadJsonFile(latent_config);
      latent::LatentConfig lc =
          FromJson<latent::LatentConfig>(lj.contains("model") ? lj["model"] : lj, "model");
      const std::string enc = f["mase_encoder"].get<std::string>();
      lc.speech_dim = mase::LoadMaseModelConfig(enc + "/config.json").width;
      SeedEverything(2);
      latent::LatentSpace space(lc, mase::EncoderFingerprint(enc));
      io::Checkpoint ck;
      ck.model = space.State();
      ck.config = {{"model", ToJson(space.config())},
                   {"encoder", {{"fingerprint", space.encoder_fingerprint()}, {"dir", enc}}}};
      io::SaveCheckpoint(latent_dir, ck);
      j["output_supervision"]["latent"] = latent_dir;
      made["latent"] = {{"random_latent", latent_config}};
    }
    // One log record after the warm-up, one at the end: the timed window of
    // exactly `steps` steps.
    j["train"]["steps"] = warmup + steps;
    j["train"]["log_every"] = warmup;
    j["train"]["checkpoint_every"] = warmup + steps;
    j["train"]["validate_every"] = warmup + steps + 1;
    if (!device.empty()) j["train"]["device"] = device;
    const train::RunConfig cfg =
        WithContext("config '" + file + "'", [&] { return FromJson<train::RunConfig>(j); });
    WriteClips(work + "/data", clips, seconds);
    train::TrainOptions o;
    o.data = work + "/data";
    o.output = work + "/run";
    const auto t0 = std::chrono::steady_clock::now();
    const train::RunResult r = train::Train(cfg, o);
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ETHEAD_CHECK(r.final_step == warmup + steps, "train_bench: the run stopped at step ",
                 r.final_step);
    const auto& fc = cfg.model.features;
    Json out = {{"config", file},
                {"sets", sets},
                {"device", cfg.train.device},
                {"torch", CollectSystemInfo().torch_version},
                {"batch", cfg.train.batch},
                {"bf16", cfg.train.bf16},
                {"backbones", cfg.train.backbones},
                {"content", fc.content},
                {"emotion", fc.emotion},
                {"enhancement", fc.enhancement},
                {"lambda_emo", cfg.output_supervision.lambda_emo},
                {"generator_width", cfg.model.face.width},
                {"generator_layers", cfg.model.face.layers},
                {"warmup_steps", warmup},
                {"timed_steps", steps},
                {"steps_per_s", r.last_train.value("steps_per_s", 0.0)},
                {"loss_terms", r.last_train.value("loss", Json::object())},
                {"wall_s", wall},
                {"work", work},
                {"made", made}};
    if (r.last_train.contains("peak_gpu_mib")) out["peak_gpu_mib"] = r.last_train["peak_gpu_mib"];
    if (!profile.empty()) {
      // Two more steps of the same run, resumed from its checkpoint.
      train::RunConfig more = cfg;
      more.train.steps = warmup + steps + 2;
      more.train.checkpoint_every = more.train.steps;
      more.train.validate_every = more.train.steps + 1;
      o.resume = true;
      bench::Profile(
          ParseDevice(cfg.train.device),
          [&] {
            const train::RunResult p = train::Train(more, o);
            ETHEAD_CHECK(p.final_step == more.train.steps,
                         "train_bench --profile: the run stopped at step ", p.final_step);
          },
          profile, "two training steps");
      out["profile"] = profile;
    }
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "train_bench: %s\n", e.what());
    return 1;
  }
}
