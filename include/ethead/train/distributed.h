// Data-parallel training across processes through LibTorch's c10d process
// groups, the engine under PyTorch's DistributedDataParallel. A process
// group is set up from the environment `torchrun` sets (RANK, WORLD_SIZE,
// LOCAL_RANK, MASTER_ADDR, MASTER_PORT) with a TCP store on the master; the
// backend is Gloo (CPU tensors, and CUDA tensors staged through the host).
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

  int64_t rank() const;
  int64_t world() const;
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
