// MASE pre-training speed (not a ctest): one self-distillation step (the
// teacher's forward, the student's forward and backward, gradient clipping,
// AdamW, the teacher EMA) on random batches of the configuration's geometry.
//
//   mase_bench [--config configs/mase.json] [--set model.k=v ...] [--batch 64]
//              [--steps 10] [--warmup 3] [--device auto] [--precision bf16|fp32]
//              [--profile trace.json]
//
// Prints one JSON line per visual mask ratio (the schedule's start and end:
// the student sees most and fewest visual tokens) with clips per second,
// milliseconds per step, peak GPU memory, the model FLOPs of one step (matrix
// products counted from the geometry, forward once for the teacher and three
// times for the student's forward + backward) and the model-FLOPs utilisation
// against --peak-tflops (989.4: the H100/H200 SXM dense bf16 figure).
//
// --profile writes a Chrome trace (PyTorch's Kineto profiler, CPU and CUDA
// activity) of two more steps at the schedule's start to that file; the step's
// phases are marked as user scopes ("mase.teacher", "mase.student",
// "step.backward", ...). bench/trace_summary.py turns it into a table: GPU
// busy time, time per phase and the kernels that take it.
#include <ATen/ATen.h>
#include <ATen/record_function.h>
#include <torch/types.h>

#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "ethead/core/args.h"
#include "ethead/core/config.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/mase/config.h"
#include "ethead/mase/self_distillation.h"
#include "ethead/train/autocast.h"
#include "ethead/train/optimizer.h"
#include "kineto_profile.h"

using namespace ethead;

namespace {

// Multiply-accumulate FLOPs (2 per MAC) of the matrix products of one
// forward pass of a network whose student sees `visual_tokens` visual tokens.
double ForwardFlops(const mase::MaseConfig& c, int64_t visual_tokens) {
  const double d = static_cast<double>(c.width), ff = c.mlp_ratio * d;
  const double la = static_cast<double>(c.AudioTokens() + 1);  // + CLS
  const double lv = static_cast<double>(visual_tokens);
  auto vit_block = [&](double l) { return 2 * l * (4 * d * d + 2 * d * ff) + 4 * l * l * d; };
  double f = 2.0 * c.AudioTokens() * c.audio.patch_time * c.audio.patch_freq * d;
  f += c.audio.depth * vit_block(la);
  double memory = static_cast<double>(c.PlaceholderTokens());
  if (c.visual_branch) {
    f += 2 * lv * (c.visual.tubelet_frames * c.visual.patch_size * c.visual.patch_size * 3) * d;
    f += c.visual.depth * vit_block(lv);
    memory = lv;
  }
  // A fusion block: self-attention of the audio stream, cross-attention to
  // the visual (or placeholder) memory, the feed-forward.
  const double fusion = 2 * la * 4 * d * d + 4 * la * la * d  // self-attention
                        + 2 * la * 2 * d * d + 2 * memory * 2 * d * d + 4 * la * memory * d +
                        2 * la * 2 * d * ff;
  f += c.fusion.depth * fusion;
  const auto& h = c.head;
  f += 2.0 * (d * h.hidden_dim + (h.layers - 2) * double(h.hidden_dim) * h.hidden_dim +
              double(h.hidden_dim) * h.bottleneck_dim + double(h.bottleneck_dim) * h.out_dim);
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string config_file = "configs/mase.json", device = "auto", precision = "bf16", profile;
    std::vector<std::string> sets;
    int64_t batch = 64, steps = 10, warmup = 3;
    double peak_tflops = 989.4;
    ArgParser args("mase_bench", "[options]", "MASE pre-training step speed on random batches");
    args.AddString("config", &config_file, "MASE config file (its \"model\" section)");
    args.AddRepeated("set", &sets, "model.key=value override");
    args.AddInt("batch", &batch, "clips per step (default 64, the paper's)");
    args.AddInt("steps", &steps, "timed steps per ratio (default 10)");
    args.AddInt("warmup", &warmup, "untimed steps first (default 3)");
    args.AddString("device", &device, "cpu | cuda[:N] | auto");
    args.AddString("precision", &precision, "bf16 (autocast, CUDA only) | fp32");
    args.AddDouble("peak-tflops", &peak_tflops, "the device's dense peak for the MFU");
    args.AddString("profile", &profile, "write a Chrome trace of two steps to this file");
    if (!args.Parse(argc - 1, argv + 1)) return 0;
    ETHEAD_CHECK(batch >= 1 && steps >= 1 && warmup >= 0, "--batch and --steps must be >= 1");
    ETHEAD_CHECK(precision == "bf16" || precision == "fp32", "--precision: bf16 or fp32, got '",
                 precision, "'");
    const c10::Device dev = ParseDevice(device);
    const bool bf16 = precision == "bf16" && dev.is_cuda();
    const mase::MaseConfig cfg = mase::LoadMaseModelConfig(config_file, sets);

    torch::manual_seed(0);
    mase::SelfDistillation model(cfg);
    model->to(dev);
    model->train();
    std::vector<std::pair<std::string, at::Tensor>> named;
    int64_t n_params = 0;
    for (auto& p : model->StudentParameters()) {
      named.emplace_back("p" + std::to_string(named.size()), p);
      n_params += p.numel();
    }
    train::OptimizerConfig oc;
    oc.grad_clip = 3.0;
    train::AdamW optim(named, oc);

    const auto f32 = at::TensorOptions().device(dev).dtype(at::kFloat);
    mase::MaseBatch b;
    b.mel = at::randn({batch, cfg.MelFrames(), cfg.audio.mel.n_mels}, f32) * 2.0 - 8.0;
    b.saliency = at::rand({batch, cfg.MelFrames()}, f32) * 2.0;
    b.frames = at::randint(
        0, 256, {batch, cfg.window_frames, 3, cfg.visual.image_size, cfg.visual.image_size},
        f32.dtype(at::kByte));

    // The schedule's two ends: step 0 of 1 (ratio start) and step 1 of 1 (ratio end).
    for (int64_t at_step : {int64_t{0}, int64_t{1}}) {
      auto step = [&] {
        optim.ZeroGrad();
        mase::MaseStepOutput out;
        {
          train::Autocast autocast(bf16);
          out = model->Forward(b, at_step, 1);
        }
        {
          RECORD_USER_SCOPE("step.backward");
          out.loss.backward();
        }
        {
          RECORD_USER_SCOPE("step.clip");
          optim.ClipGradients();
        }
        {
          RECORD_USER_SCOPE("step.adamw");
          optim.Step(oc.lr);
        }
        RECORD_USER_SCOPE("step.ema");
        model->UpdateTeacher(at_step, 1);
      };
      ResetPeakCudaMemory(dev);
      const double seconds =
          TimeSeconds(dev, step, static_cast<int>(steps), static_cast<int>(warmup));
      const int64_t k = cfg.visual_branch ? mase::VisualMaskCount(cfg, at_step, 1) : 0;
      const double flops =
          batch * (ForwardFlops(cfg, cfg.VisualTokens()) +
                   3.0 * ForwardFlops(cfg, cfg.visual_branch ? cfg.VisualTokens() - k : 0));
      const double tflops = flops / seconds / 1e12;
      std::printf(
          "{\"device\": \"%s\", \"precision\": \"%s\", \"batch\": %lld, \"visual_mask_ratio\": "
          "%.3f, \"student_params\": %lld, \"ms_per_step\": %.2f, \"clips_per_s\": %.1f, "
          "\"peak_gpu_mib\": %.0f, \"step_tflop\": %.4g, \"achieved_tflops\": %.1f, "
          "\"mfu\": %.3f}\n",
          dev.str().c_str(), bf16 ? "bf16" : "fp32", static_cast<long long>(batch),
          cfg.visual_branch ? double(k) / cfg.VisualTokens() : 0.0,
          static_cast<long long>(n_params), seconds * 1e3, batch / seconds, PeakCudaMemoryMiB(dev),
          flops / 1e12, tflops, tflops / peak_tflops);
      std::fflush(stdout);
      if (!profile.empty() && at_step == 0)
        bench::Profile(
            dev, [&] { step(), step(); }, profile, "two steps");
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
