// Data-parallel training across processes through LibTorch's c10d process
// groups, the engine under PyTorch's DistributedDataParallel. A process
// group is set up from the environment `torchrun` sets (RANK, WORLD_SIZE,
// LOCAL_RANK, MASTER_ADDR, MASTER_PORT) with a TCP store on the master; the
// backend is NCCL for CUDA devices where ethead was built with it (device
// tensors, no host round trip), Gloo otherwise (CPU tensors, and CUDA tensors
// staged through the host).
//
// Each step every process computes the gradients of its shard of the batch
// (data/motion_dataset.h's WindowSampler shards without overlap); the
// gradients are averaged in buckets of about `bucket_mb` (flattened, one
// asynchronous all-reduce per bucket, all in flight at once), so every
// process applies the same update and the parameters stay identical.
#ifndef ETHEAD_TRAIN_DISTRIBUTED_H_
#define ETHEAD_TRAIN_DISTRIBUTED_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace ethead::train {

struct DistributedEnv {
  int64_t rank = 0, world = 1, local_rank = 0;
  std::string master_addr = "127.0.0.1";
  int port = 29500;
  // From the environment; WORLD_SIZE unset means a single process. Errors
  // name the variable and its bad value.
  static DistributedEnv FromEnvironment();
};

class Distributed {
 public:
  Distributed(const DistributedEnv& env, const c10::Device& device, double bucket_mb = 25.0);
  ~Distributed();
  Distributed(Distributed&&) noexcept;
  static Distributed FromEnvironment(const c10::Device& device);

  // The process groups this build can create: "nccl" (CUDA builds that
  // found nccl.h) and "gloo" (LibTorch with Gloo's headers, e.g. Debian's).
  static std::vector<std::string> Backends();
  // The device a process works on, from a device spec (core/device.h):
  // "cuda", and "auto" on a CUDA machine, become cuda:LOCAL_RANK (one process
  // per GPU, as torchrun starts them); "cuda:N" and "cpu" stay.
  static c10::Device ProcessDevice(const std::string& spec, const DistributedEnv& env);

  int64_t rank() const;
  int64_t world() const;
  const std::string& backend() const;  // "NCCL" or "Gloo"
  // Averages the gradients of `params` over all processes (undefined
  // gradients are treated as zero and become defined).
  void AllReduceGradients(const std::vector<std::pair<std::string, at::Tensor>>& params);
  // The sum of `t` over all processes (a new tensor on t's device).
  at::Tensor AllReduceSum(const at::Tensor& t);
  // Copies rank 0's values of `params` to every process.
  void Broadcast(const std::vector<std::pair<std::string, at::Tensor>>& params);
  void Barrier();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_DISTRIBUTED_H_
