// The process group of one process on each backend this build has (Gloo on
// the CPU, NCCL on a GPU): collectives run on the device's tensors and give
// the one-process results. Two processes against one: distributed_test.py.
#include <ATen/ATen.h>
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>

#include "ethead/core/device.h"
#include "ethead/train/distributed.h"

namespace ethead::train {
namespace {

int FreePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t n = sizeof(a);
  const bool ok = bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0 &&
                  getsockname(s, reinterpret_cast<sockaddr*>(&a), &n) == 0;
  close(s);
  return ok ? ntohs(a.sin_port) : 29533;
}

bool Has(const std::string& backend) {
  const auto b = Distributed::Backends();
  return std::find(b.begin(), b.end(), backend) != b.end();
}

void CheckOneProcess(const c10::Device& device, const std::string& backend) {
  DistributedEnv env;
  env.port = FreePort();
  Distributed d(env, device);
  EXPECT_EQ(d.backend(), backend);
  EXPECT_EQ(d.world(), 1);
  const auto opts = at::TensorOptions().device(device);
  const at::Tensor t = at::arange(5, opts.dtype(at::kFloat));
  const at::Tensor s = d.AllReduceSum(t);
  EXPECT_EQ(s.device(), device);
  EXPECT_TRUE(at::equal(s.cpu(), t.cpu()));

  // Gradients: the mean over one process is the gradient itself; a missing
  // gradient becomes zeros; a frozen parameter is left alone.
  at::Tensor a = at::randn({3, 4}, opts).requires_grad_(),
             b = at::randn({7}, opts).requires_grad_();
  at::Tensor frozen = at::randn({2}, opts);
  (a.pow(2).sum()).backward();
  const at::Tensor ga = a.grad().clone();
  d.AllReduceGradients({{"a", a}, {"b", b}, {"frozen", frozen}});
  EXPECT_TRUE(at::equal(a.grad().cpu(), ga.cpu()));
  ASSERT_TRUE(b.grad().defined());
  EXPECT_EQ(b.grad().abs().sum().item<float>(), 0.0f);
  EXPECT_FALSE(frozen.grad().defined());

  const at::Tensor before = a.detach().clone();
  d.Broadcast({{"a", a}});
  EXPECT_TRUE(at::equal(a.detach().cpu(), before.cpu()));
  d.Barrier();
}

TEST(Distributed, OneProcessGlooOnTheCpu) {
  if (!Has("gloo")) GTEST_SKIP() << "this LibTorch has no Gloo headers";
  CheckOneProcess(c10::Device(c10::kCPU), "Gloo");
}

TEST(Distributed, OneProcessNcclOnCuda) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  if (!Has("nccl")) GTEST_SKIP() << "built without NCCL";
  CheckOneProcess(c10::Device(c10::kCUDA, 0), "NCCL");
}

TEST(Distributed, ProcessDeviceFollowsLocalRank) {
  DistributedEnv env;
  env.local_rank = 3;
  EXPECT_EQ(Distributed::ProcessDevice("cpu", env), c10::Device(c10::kCPU));
  if (!CudaAvailable()) {
    EXPECT_EQ(Distributed::ProcessDevice("auto", env), c10::Device(c10::kCPU));
    return;
  }
  env.local_rank = CudaDeviceCount() - 1;
  EXPECT_EQ(Distributed::ProcessDevice("cuda", env),
            c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(env.local_rank)));
  EXPECT_EQ(Distributed::ProcessDevice("cuda:0", env), c10::Device(c10::kCUDA, 0));
  env.local_rank = CudaDeviceCount();
  EXPECT_THROW(Distributed::ProcessDevice("cuda", env), std::exception);
}

}  // namespace
}  // namespace ethead::train
