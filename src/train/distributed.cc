#include "ethead/train/distributed.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <chrono>
#include <cstdlib>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/csrc/distributed/c10d/Types.hpp>
#include <torch/csrc/distributed/c10d/Work.hpp>
// Which process groups this LibTorch can give: PyTorch's wheels ship LibTorch
// without Gloo's headers, Debian's has them; NCCL where cmake/nccl.cmake found
// nccl.h (a CUDA build; it defines ETHEAD_WITH_NCCL and USE_C10D_NCCL).
#if __has_include(<gloo/algorithm.h>)
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#define ETHEAD_HAVE_GLOO 1
#else
#define ETHEAD_HAVE_GLOO 0
#endif
#if defined(ETHEAD_WITH_NCCL)
#include <c10/cuda/CUDAFunctions.h>

#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#define ETHEAD_HAVE_NCCL 1
#else
#define ETHEAD_HAVE_NCCL 0
#endif

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"

namespace ethead::train {
namespace {

int64_t EnvInt(const char* name, int64_t fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long long x = std::strtoll(v, &end, 10);
  ETHEAD_CHECK(end && *end == '\0', "environment variable ", name, "='", v, "' is not an integer");
  return x;
}

}  // namespace

DistributedEnv DistributedEnv::FromEnvironment() {
  DistributedEnv e;
  e.world = EnvInt("WORLD_SIZE", 1);
  e.rank = EnvInt("RANK", 0);
  e.local_rank = EnvInt("LOCAL_RANK", e.rank);
  e.port = static_cast<int>(EnvInt("MASTER_PORT", 29500));
  if (const char* a = std::getenv("MASTER_ADDR"); a && *a) e.master_addr = a;
  ETHEAD_CHECK(e.world >= 1, "WORLD_SIZE=", e.world, ": must be >= 1");
  ETHEAD_CHECK(e.rank >= 0 && e.rank < e.world, "RANK=", e.rank, " outside WORLD_SIZE=", e.world);
  ETHEAD_CHECK(e.local_rank >= 0, "LOCAL_RANK=", e.local_rank, ": must be >= 0");
  ETHEAD_CHECK(e.port > 0 && e.port < 65536, "MASTER_PORT=", e.port, ": not a port");
  return e;
}

std::vector<std::string> Distributed::Backends() {
  std::vector<std::string> b;
  if (ETHEAD_HAVE_NCCL) b.push_back("nccl");
  if (ETHEAD_HAVE_GLOO) b.push_back("gloo");
  return b;
}

c10::Device Distributed::ProcessDevice(const std::string& spec, const DistributedEnv& env) {
  if (spec == "cuda" || (spec == "auto" && CudaAvailable())) {
    ETHEAD_CHECK(env.local_rank < CudaDeviceCount(), "distributed: LOCAL_RANK=", env.local_rank,
                 " but only ", CudaDeviceCount(), " CUDA device(s) visible (one process per GPU)");
    return c10::Device(c10::kCUDA, static_cast<c10::DeviceIndex>(env.local_rank));
  }
  return ParseDevice(spec);
}

struct Distributed::Impl {
  DistributedEnv env;
  c10::Device device{c10::kCPU};
  int64_t bucket_bytes = 0;
  bool on_device = false;  // the collectives take device tensors (NCCL)
  std::string backend;
  c10::intrusive_ptr<c10d::TCPStore> store;
#if ETHEAD_HAVE_NCCL
  c10::intrusive_ptr<c10d::ProcessGroupNCCL> nccl;
#endif
#if ETHEAD_HAVE_GLOO
  c10::intrusive_ptr<c10d::ProcessGroupGloo> gloo;
#endif

  // f(process group) on the one this process has (their base classes differ
  // between LibTorch 1.13 and 2.x, so no common pointer type).
  template <class F>
  c10::intrusive_ptr<c10d::Work> Call([[maybe_unused]] F&& f) {
#if ETHEAD_HAVE_NCCL
    if (nccl) return f(*nccl);
#endif
#if ETHEAD_HAVE_GLOO
    if (gloo) return f(*gloo);
#endif
    ETHEAD_FAIL("distributed: no process group");
  }

  // In place on every tensor of `flats`, all in flight at once. Gloo reduces
  // host tensors, so device tensors are staged through the host; NCCL
  // reduces them where they are, and wait() only orders the current stream
  // after the collective (no host synchronisation).
  void AllReduce(std::vector<at::Tensor>& flats) {
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    std::vector<std::vector<at::Tensor>> bufs;
    bufs.reserve(flats.size());
    for (auto& f : flats) {
      const bool stage = f.is_cuda() && !on_device;
      bufs.push_back({stage ? f.cpu() : f});
      works.push_back(Call([&](auto& pg) { return pg.allreduce(bufs.back()); }));
    }
    for (size_t i = 0; i < works.size(); ++i) {
      works[i]->wait();
      if (!bufs[i][0].is_same(flats[i])) flats[i].copy_(bufs[i][0]);
    }
  }
  // Rank 0's values of `t` on every process, in place.
  void Broadcast(const at::Tensor& t) {
    std::vector<at::Tensor> buf{on_device ? t.detach().contiguous().clone()
                                          : t.detach().cpu().contiguous()};
    c10d::BroadcastOptions o;
    o.rootRank = 0;
    Call([&](auto& pg) { return pg.broadcast(buf, o); })->wait();
    const_cast<at::Tensor&>(t).copy_(buf[0]);
  }
  void Barrier() {
    c10d::BarrierOptions o;
    if (on_device) o.device_ids = {device.index()};
    Call([&](auto& pg) { return pg.barrier(o); })->wait();
  }
};

Distributed::Distributed(const DistributedEnv& env, const c10::Device& device, double bucket_mb)
    : impl_(std::make_unique<Impl>()) {
  // Chosen before the store: rank 0's would wait for the other ranks first.
  const bool nccl = ETHEAD_HAVE_NCCL && device.is_cuda();
  ETHEAD_CHECK(nccl || ETHEAD_HAVE_GLOO, "distributed training on ", device.str(),
               ": this LibTorch has no process group for it (",
               device.is_cuda() ? "ethead was built without NCCL's nccl.h"
                                : "a PyTorch wheel ships LibTorch without Gloo's headers",
               "); see docs/distributed.md");
  impl_->env = env;
  impl_->device = device;
  impl_->on_device = nccl;
  impl_->backend = nccl ? "NCCL" : "Gloo";
  impl_->bucket_bytes = static_cast<int64_t>(bucket_mb * 1024 * 1024);
  c10d::TCPStoreOptions o;
  o.port = static_cast<std::uint16_t>(env.port);
  o.isServer = env.rank == 0;
  o.numWorkers = static_cast<std::size_t>(env.world);
  o.timeout = std::chrono::minutes(5);
  impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, o);
  [[maybe_unused]] const int rank = static_cast<int>(env.rank), world = static_cast<int>(env.world);
#if ETHEAD_HAVE_NCCL
  if (nccl) {
    c10::cuda::set_device(device.index());  // NCCL's communicator binds the current device
    impl_->nccl = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, rank, world);
  }
#endif
#if ETHEAD_HAVE_GLOO
  if (!nccl) {
    auto opts = c10d::ProcessGroupGloo::Options::create();
    opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(env.master_addr));
    impl_->gloo = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, rank, world, opts);
  }
#endif
  spdlog::info("distributed: rank {} of {} on {} ({}, master {}:{})", env.rank, env.world,
               device.str(), impl_->backend, env.master_addr, env.port);
}

Distributed::~Distributed() = default;
Distributed::Distributed(Distributed&&) noexcept = default;

Distributed Distributed::FromEnvironment(const c10::Device& device) {
  return Distributed(DistributedEnv::FromEnvironment(), device);
}

int64_t Distributed::rank() const { return impl_->env.rank; }
int64_t Distributed::world() const { return impl_->env.world; }
const std::string& Distributed::backend() const { return impl_->backend; }

void Distributed::AllReduceGradients(
    const std::vector<std::pair<std::string, at::Tensor>>& params) {
  at::NoGradGuard no_grad;
  // Buckets of consecutive parameters of one dtype and device.
  std::vector<std::vector<at::Tensor>> buckets(1);
  int64_t bytes = 0;
  for (const auto& [name, p] : params) {
    if (!p.requires_grad()) continue;
    if (!p.grad().defined()) const_cast<at::Tensor&>(p).mutable_grad() = at::zeros_like(p);
    const at::Tensor& g = p.grad();
    if (!buckets.back().empty() && (bytes + g.nbytes() > static_cast<size_t>(impl_->bucket_bytes) ||
                                    buckets.back().front().scalar_type() != g.scalar_type())) {
      buckets.emplace_back();
      bytes = 0;
    }
    buckets.back().push_back(g);
    bytes += static_cast<int64_t>(g.nbytes());
  }
  std::vector<at::Tensor> flats;
  for (const auto& b : buckets) {
    std::vector<at::Tensor> views;
    for (const auto& g : b) views.push_back(g.reshape({-1}));
    flats.push_back(at::cat(views));
  }
  impl_->AllReduce(flats);
  const double inv = 1.0 / static_cast<double>(impl_->env.world);
  for (size_t i = 0; i < buckets.size(); ++i) {
    flats[i].mul_(inv);
    int64_t off = 0;
    for (auto& g : buckets[i]) {
      const int64_t n = g.numel();
      g.copy_(flats[i].narrow(0, off, n).view(g.sizes()));
      off += n;
    }
  }
}

at::Tensor Distributed::AllReduceSum(const at::Tensor& t) {
  std::vector<at::Tensor> flats{t.detach().clone()};
  impl_->AllReduce(flats);
  return flats[0];
}

void Distributed::Broadcast(const std::vector<std::pair<std::string, at::Tensor>>& params) {
  at::NoGradGuard no_grad;
  for (const auto& [name, p] : params) impl_->Broadcast(p);
}

void Distributed::Barrier() { impl_->Barrier(); }

}  // namespace ethead::train
