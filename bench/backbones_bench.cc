// Benchmark and full-size parity check of the speech backbones (not a ctest).
//
//   backbones_bench speed [--device cpu|cuda] [--seconds 10] [--iters 5] [--dtype fp32|bf16|both]
//     WavLM-base-plus and emotion2vec-base (full-size configs, random weights)
//     on one clip; prints milliseconds per forward pass.
//   backbones_bench parity DIR
//     DIR holds <name>.safetensors/.json (make_fixtures.py --regen) and
//     <name>_expected.npz (make_fixtures.py --full, from the references) for
//     wavlm_base_plus, wavlm_large, emotion2vec_base; prints the max abs error
//     of every model over all hidden states and fails above 1e-4.
#include <ATen/ATen.h>
#include <torch/types.h>

#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>

#include "ethead/backbones/emotion2vec.h"
#include "ethead/backbones/wavlm.h"
#include "ethead/core/args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/system_info.h"
#include "ethead/io/npy.h"

using namespace ethead;
using namespace ethead::backbones;

namespace {

double TimeMs(const std::function<void()>& fn, const c10::Device& dev, int iters) {
  return TimeSeconds(dev, fn, iters, /*warmups=*/2) * 1e3;
}

int Speed(int argc, char** argv) {
  std::string device = "cpu", dtype = "both";
  double seconds = 10;
  int64_t iters = 5;
  ArgParser args("backbones_bench speed", "[options]",
                 "Speed of WavLM-base-plus and emotion2vec-base");
  args.AddString("device", &device, "cpu | cuda[:N] | auto");
  args.AddString("dtype", &dtype, "fp32 | bf16 | both");
  args.AddDouble("seconds", &seconds, "audio length in seconds (default 10)");
  args.AddInt("iters", &iters, "timed iterations (after 2 warm-up runs)");
  if (!args.Parse(argc, argv)) return 0;
  const c10::Device dev = ParseDevice(device);
  torch::manual_seed(0);
  WavLM wavlm(WavLMConfig::BasePlus());
  Emotion2vec e2v(Emotion2vecConfig::Base());
  wavlm->eval();
  e2v->eval();
  const int64_t samples = static_cast<int64_t>(seconds * 16000);
  std::printf("device %s, %.1f s of audio (%lld samples), %lld iterations, %d threads\n",
              dev.str().c_str(), seconds, static_cast<long long>(samples),
              static_cast<long long>(iters), at::get_num_threads());
  for (const char* dt : {"fp32", "bf16"}) {
    if (dtype != "both" && dtype != dt) continue;
    const auto type = std::string(dt) == "fp32" ? torch::kFloat : torch::kBFloat16;
    wavlm->to(dev, type);
    e2v->to(dev, type);
    at::Tensor audio = (torch::randn({1, samples}) * 0.1).to(dev, type);
    torch::InferenceMode guard;
    double w = TimeMs([&] { wavlm->forward(audio); }, dev, static_cast<int>(iters));
    double e = TimeMs([&] { e2v->forward(audio); }, dev, static_cast<int>(iters));
    std::printf("%s  wavlm-base-plus %.1f ms   emotion2vec-base %.1f ms\n", dt, w, e);
  }
  return 0;
}

int Parity(const std::string& dir) {
  double worst = 0;
  int checked = 0;
  for (const std::string name : {"wavlm_base_plus", "wavlm_large", "emotion2vec_base"}) {
    const std::string w = dir + "/" + name + ".safetensors";
    const std::string ref_path = dir + "/" + name + "_expected.npz";
    if (!std::filesystem::exists(w) || !std::filesystem::exists(ref_path)) {
      std::printf("%-16s not present, skipped\n", name.c_str());
      continue;
    }
    io::TensorMap ref = io::ReadNpz(ref_path);
    at::Tensor expected = ref.at("hidden_states");
    std::vector<at::Tensor> got;
    {
      torch::InferenceMode guard;
      if (name.rfind("wavlm", 0) == 0) {
        auto out = LoadWavLM(w)->forward(ref.at("audio"));
        got = out.hidden_states;
        got.push_back(out.last_hidden_state);
        expected = at::cat({expected, ref.at("last_hidden_state").unsqueeze(0)}, 0);
      } else {
        auto out = LoadEmotion2vec(w)->forward(ref.at("audio"));
        got = out.hidden_states;
      }
    }
    ETHEAD_CHECK(static_cast<int64_t>(got.size()) == expected.size(0), name, ": ", got.size(),
                 " states, reference ", expected.size(0));
    double err = 0, scale = 0;
    for (size_t i = 0; i < got.size(); ++i) {
      err = std::max(
          err, (got[i].to(at::kDouble) - expected[i].to(at::kDouble)).abs().max().item<double>());
      scale = std::max(scale, expected[i].abs().max().item<double>());
    }
    std::printf("%-16s %zu states of (%lld, %lld, %lld): max abs error %.3g (max |value| %.3g)\n",
                name.c_str(), got.size(), static_cast<long long>(got[0].size(0)),
                static_cast<long long>(got[0].size(1)), static_cast<long long>(got[0].size(2)), err,
                scale);
    worst = std::max(worst, err);
    ++checked;
  }
  std::printf("checked %d models, worst %.3g (limit 1e-4)\n", checked, worst);
  return checked > 0 && worst <= 1e-4 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc >= 2 && std::string(argv[1]) == "speed") return Speed(argc - 2, argv + 2);
    if (argc == 3 && std::string(argv[1]) == "parity") return Parity(argv[2]);
    std::fprintf(stderr, "usage: backbones_bench speed [options] | parity DIR\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "backbones_bench: error: %s\n", e.what());
    return 1;
  }
}
