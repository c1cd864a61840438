#include "ethead/train/distributed.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <chrono>
#include <cstdlib>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/csrc/distributed/c10d/Types.hpp>
// PyTorch's wheels ship LibTorch without Gloo's headers; Debian's has them.
#if __has_include(<gloo/algorithm.h>)
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#define ETHEAD_HAVE_GLOO 1
#else
#define ETHEAD_HAVE_GLOO 0
#endif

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
  ETHEAD_CHECK(e.port > 0 && e.port < 65536, "MASTER_PORT=", e.port, ": not a port");
  return e;
}

struct Distributed::Impl {
  DistributedEnv env;
  c10::Device device{c10::kCPU};
  int64_t bucket_bytes = 0;
  c10::intrusive_ptr<c10d::TCPStore> store;
#if ETHEAD_HAVE_GLOO
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;

  // Gloo reduces host tensors; device tensors are staged through the host.
  void AllReduce(std::vector<at::Tensor>& flats) {
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    std::vector<std::vector<at::Tensor>> bufs;
    bufs.reserve(flats.size());
    for (auto& f : flats) {
      bufs.push_back({f.is_cuda() ? f.cpu() : f});
      works.push_back(pg->allreduce(bufs.back()));
    }
    for (size_t i = 0; i < works.size(); ++i) {
      works[i]->wait();
      if (flats[i].is_cuda()) flats[i].copy_(bufs[i][0]);
    }
  }
  void Broadcast(std::vector<at::Tensor>& buf, const c10d::BroadcastOptions& o) {
    pg->broadcast(buf, o)->wait();
  }
  void Barrier() { pg->barrier()->wait(); }
#else
  [[noreturn]] static void NoGloo() {
    ETHEAD_FAIL(
        "distributed training: this LibTorch (a PyTorch wheel) was installed without Gloo's "
        "headers, so ethead was built without a process group; build against Debian's "
        "libtorch-dev (see docs/distributed.md)");
  }
  void AllReduce(std::vector<at::Tensor>&) { NoGloo(); }
  void Broadcast(std::vector<at::Tensor>&, const c10d::BroadcastOptions&) { NoGloo(); }
  void Barrier() { NoGloo(); }
#endif
};

Distributed::Distributed(const DistributedEnv& env, const c10::Device& device, double bucket_mb)
    : impl_(std::make_unique<Impl>()) {
#if !ETHEAD_HAVE_GLOO
  Impl::NoGloo();  // before the store: rank 0's would wait for the other ranks first
#endif
  impl_->env = env;
  impl_->device = device;
  impl_->bucket_bytes = static_cast<int64_t>(bucket_mb * 1024 * 1024);
  c10d::TCPStoreOptions o;
  o.port = static_cast<std::uint16_t>(env.port);
  o.isServer = env.rank == 0;
  o.numWorkers = static_cast<std::size_t>(env.world);
  o.timeout = std::chrono::minutes(5);
  impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, o);
#if ETHEAD_HAVE_GLOO
  auto opts = c10d::ProcessGroupGloo::Options::create();
  opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(env.master_addr));
  impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, static_cast<int>(env.rank),
                                                          static_cast<int>(env.world), opts);
#endif
  spdlog::info("distributed: rank {} of {} (Gloo, master {}:{})", env.rank, env.world,
               env.master_addr, env.port);
}

Distributed::~Distributed() = default;
Distributed::Distributed(Distributed&&) noexcept = default;

Distributed Distributed::FromEnvironment(const c10::Device& device) {
  return Distributed(DistributedEnv::FromEnvironment(), device);
}

int64_t Distributed::rank() const { return impl_->env.rank; }
int64_t Distributed::world() const { return impl_->env.world; }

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
  for (const auto& [name, p] : params) {
    std::vector<at::Tensor> buf{p.detach().cpu().contiguous()};
    c10d::BroadcastOptions o;
    o.rootRank = 0;
    impl_->Broadcast(buf, o);
    const_cast<at::Tensor&>(p).copy_(buf[0]);
  }
}

void Distributed::Barrier() { impl_->Barrier(); }

}  // namespace ethead::train
