// Benchmark: FLAME skinning of 10,000 frames (random shape, expression, jaw
// and neck) on the CPU or a GPU, in chunks, float32, under InferenceMode.
// usage: flame_lbs_bench [model.npz|synthetic] [cpu|cuda] [frames] [chunk]
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <c10/core/InferenceMode.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "ethead/core/device.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/synthetic.h"

int main(int argc, char** argv) {
  using namespace ethead::flame;
  const std::string src = argc > 1 ? argv[1] : "synthetic";
  const c10::Device device = ethead::ParseDevice(argc > 2 ? argv[2] : "cpu");
  const int64_t frames = argc > 3 ? std::atoll(argv[3]) : 10000;
  const int64_t chunk = argc > 4 ? std::atoll(argv[4]) : 64;
  const FlameModel base = src == "synthetic"
                              ? FlameModel::FromArrays(MakeSyntheticFlame(0).model, "synthetic")
                              : FlameModel::Load(src);
  const FlameModel model = base.To(device, at::kFloat);
  c10::InferenceMode guard;
  auto opts = at::TensorOptions().device(device).dtype(at::kFloat);
  at::manual_seed(0);
  FlameParams p;
  p.shape = at::randn({1, 100}, opts);
  at::Tensor exp = at::randn({1, frames, 50}, opts), jaw = at::randn({1, frames, 3}, opts) * 0.1,
             neck = at::randn({1, frames, 3}, opts) * 0.2;
  auto sync = [&] { ethead::Synchronize(device); };
  auto run = [&](int64_t n) {
    double checksum = 0;
    for (int64_t t0 = 0; t0 < n; t0 += chunk) {
      const int64_t t1 = std::min(n, t0 + chunk);
      p.expression = exp.slice(1, t0, t1);
      p.jaw_pose = jaw.slice(1, t0, t1);
      p.neck_pose = neck.slice(1, t0, t1);
      checksum += model.Forward(p).vertices.select(2, 0).sum().item<double>();
    }
    sync();
    return checksum;
  };
  run(std::min<int64_t>(frames, 2 * chunk));  // warm-up
  const auto t0 = std::chrono::steady_clock::now();
  const double checksum = run(frames);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "device %s threads %d frames %lld chunk %lld: %.3f s, %.0f frames/s, %.3f ms/frame "
      "(checksum %.3f)\n",
      device.str().c_str(), at::get_num_threads(), static_cast<long long>(frames),
      static_cast<long long>(chunk), s, frames / s, 1e3 * s / frames, checksum);
  // The device's float32 result against the CPU's float64 one (first frames).
  const int64_t n = std::min<int64_t>(frames, 100);
  const FlameModel ref = base.To(at::kCPU, at::kDouble);
  FlameParams q;
  q.shape = p.shape.to(at::kCPU, at::kDouble);
  q.expression = exp.slice(1, 0, n).to(at::kCPU, at::kDouble);
  q.jaw_pose = jaw.slice(1, 0, n).to(at::kCPU, at::kDouble);
  q.neck_pose = neck.slice(1, 0, n).to(at::kCPU, at::kDouble);
  p.expression = exp.slice(1, 0, n);
  p.jaw_pose = jaw.slice(1, 0, n);
  p.neck_pose = neck.slice(1, 0, n);
  const double err = (model.Forward(p).vertices.to(at::kCPU, at::kDouble) - ref.Forward(q).vertices)
                         .abs()
                         .max()
                         .item<double>();
  std::printf("max |vertex - float64 CPU reference| over %lld frames: %.3g m\n",
              static_cast<long long>(n), err);
  return err < 1e-5 ? 0 : 1;
}
