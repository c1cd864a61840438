// The one training loop every trainer runs (`ethead train`, `ethead pretrain`,
// `ethead train-latent`): a task supplies only what is its own (its inputs,
// model, forward step, validation and state); the loop owns the rest.
//
// RunTraining(task, options), one process of a run:
//   1. the process: its device (the loop config's "device"), and with
//      `distributed` a c10d process group from torchrun's environment
//      (train/distributed.h; NCCL on GPUs, Gloo on CPUs);
//   2. task.LoadInputs: the inputs that need no run folder, checked before
//      the folder is touched;
//   3. the run folder (train/run_folder.h: its lock, config.json, log.jsonl,
//      checkpoints/step_<N>) and, with `resume`, the newest checkpoint's
//      config.json handed to task.Build, which checks it and builds the model;
//   4. AdamW over task.Parameters(), then either the checkpoint restored
//      (model, optimiser, the task's extra state, the CPU and CUDA
//      generators, the log cut back to its step) or config.json written;
//      rank 0's parameters broadcast to every process;
//   5. the steps: task.Step (the forward of this process's shard of the
//      global batch), backward, the gradients averaged over the processes,
//      global-norm clipping, the AdamW step at the schedule's learning rate,
//      task.AfterUpdate; every `log_every` steps one log record (the window's
//      means: one device-to-host copy), a progress line with an ETA, every
//      `checkpoint_every` a checkpoint (rank 0, atomic), every
//      task.validate_every() a validation (rank 0); an allocation failure
//      becomes an error naming the step, the run, the batch and the data.
// A run resumed at its last step runs no step: it validates once (when the
// task validates) so that its result carries the figures.
#ifndef ETHEAD_TRAIN_LOOP_H_
#define ETHEAD_TRAIN_LOOP_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/checkpoint.h"
#include "ethead/train/optimizer.h"
#include "ethead/train/run_folder.h"

namespace ethead::train {

class Distributed;

// The keys every trainer's "train" section holds; each section adds its own
// (and its own defaults) by deriving from it.
struct LoopConfig {
  int64_t steps = 1000;
  int64_t batch = 64;  // the global batch: split over the processes
  OptimizerConfig optimizer;
  int64_t log_every = 50;
  int64_t checkpoint_every = 1000;
  int64_t keep_checkpoints = 3;  // newest checkpoint folders kept
  int64_t seed = 0;
  std::string device = "auto";
  template <typename V>
  void Fields(V& v) {
    v("steps", steps);
    v("batch", batch);
    v("optimizer", optimizer);
    v("log_every", log_every);
    v("checkpoint_every", checkpoint_every);
    v("keep_checkpoints", keep_checkpoints);
    v("seed", seed);
    v("device", device);
  }
  // `min_batch` and `why`: a task whose loss needs several windows per batch.
  void Validate(int64_t min_batch = 1, const char* why = "") const;
};

// What every trainer's command line gives the loop.
struct RunOptions {
  std::string output;  // run folder
  bool resume = false;
  // Data parallel over processes started by torchrun (RANK, WORLD_SIZE,
  // LOCAL_RANK, MASTER_ADDR, MASTER_PORT); a process group is set up also
  // for WORLD_SIZE 1.
  bool distributed = false;
};

// What a finished (or resumed-and-finished) run reports.
struct RunResult {
  int64_t start_step = 0, final_step = 0;
  Json last_train = Json::object();  // the last train log record
  Json last_val = Json::object();    // the last validation record (may be empty)
  std::string checkpoint;            // the newest checkpoint folder ("" on ranks > 0)
  int64_t rank = 0;                  // this process's rank (0 writes the run folder)
};

// One process's place in a run.
struct Process {
  c10::Device device{c10::kCPU};
  int64_t rank = 0, world = 1;
  Distributed* group = nullptr;  // null for a single process
  bool lead() const { return rank == 0; }
  // The sum of `t` over the processes (a new tensor; `t` itself for one).
  at::Tensor Sum(const at::Tensor& t) const;
  // The processes' equal-sized (n, ...) shards concatenated in rank order,
  // (world n, ...), detached; `local` itself for one process.
  at::Tensor Gather(const at::Tensor& local) const;
};

// One step's forward: what backward() runs on, and the device scalars logged
// (in log order; the loop adds "grad_norm").
struct StepResult {
  at::Tensor loss;
  StepWindow::Terms terms;
};

using Means = std::vector<std::pair<std::string, double>>;

class TrainingTask {
 public:
  virtual ~TrainingTask() = default;
  // "train", "pretrain", "train-latent": progress, messages, errors.
  virtual const char* name() const = 0;
  virtual const LoopConfig& loop() const = 0;
  // The inputs as an out-of-memory error names them ("data 'x'", "cache 'x'").
  virtual std::string InputsDescription() const = 0;
  // The inputs by name and path, for the run's provenance (train/provenance.h).
  virtual std::vector<std::pair<std::string, std::string>> Inputs() const { return {}; }
  // Before the run folder is opened.
  virtual void LoadInputs(const Process&) {}
  // After it: `resume_from` is the checkpoint to continue ("" for a fresh
  // run) and `saved` its config.json (null for a fresh run).
  virtual void Build(const Process& process, const std::string& resume_from, const Json& saved) = 0;
  // The optimised parameters by name: the optimiser's, the all-reduce's and
  // the broadcast's.
  virtual std::vector<std::pair<std::string, at::Tensor>> Parameters() = 0;
  // The run's config.json; a checkpoint's (which may add to it).
  virtual Json RunConfigJson() const = 0;
  virtual Json CheckpointConfigJson() const { return RunConfigJson(); }
  // The forward of step `step` (0-based) on this process's shard.
  virtual StepResult Step(int64_t step) = 0;
  // After the optimiser step of step `step` (0-based): EMA updates and the like.
  virtual void AfterUpdate(int64_t /*step*/) {}
  // The checkpoint's model tensors, and their restore (errors name `source`).
  virtual io::TensorMap State() const = 0;
  virtual void LoadState(const io::TensorMap& state, const std::string& source) = 0;
  // The task's own entries of state.json (a data sampler's position), and their restore.
  virtual Json ExtraState() const { return Json::object(); }
  virtual void SetExtraState(const Json& /*state*/, const std::string& /*origin*/) {}
  // The task's part of a train log record from the window's means (the
  // loop writes type, step, lr, grad_norm, steps_per_s and, on CUDA,
  // peak_gpu_mib), and the progress line's status (`lr`: the step's).
  virtual Json LogFields(const Means& means, double steps_per_s) const = 0;
  virtual std::string Status(const Means& means, double lr) const = 0;
  // Validation every validate_every() steps and at the last (0: never);
  // Validate logs its own records and returns the one the result carries
  // (empty when nothing was validated). Rank 0 only.
  virtual int64_t validate_every() const { return 0; }
  virtual Json Validate(int64_t /*step*/) { return Json::object(); }
  // Appends one record to log.jsonl (rank 0; a no-op elsewhere). Set by the loop.
  void Log(const Json& record) const;

 private:
  friend class Loop;
  RunFolder* folder_ = nullptr;
};

// Runs (or resumes) `task` in options.output; throws ethead::Error naming the
// folder, file or config key on bad input.
RunResult RunTraining(TrainingTask& task, const RunOptions& options);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_LOOP_H_
