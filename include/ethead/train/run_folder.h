// The run folder every trainer writes (`ethead train`, `ethead pretrain`):
//   <run>/config.json      the resolved configuration of a fresh run
//   <run>/log.jsonl        one JSON record per line, appended
//   <run>/checkpoints/step_<N>/   io/checkpoint.h folders, the newest
//                          `keep` kept
//   <run>/run.lock         the writer's lock: {"pid", "host"}
// One process writes a run folder at a time: the writer holds an exclusive
// flock(2) on run.lock for its lifetime. The kernel drops the lock when the
// process ends, however it ends (kill -9 included), so a lock file left by a
// dead writer never blocks; a second live writer gets an ethead::Error naming
// the folder and the owner's pid and host. The lock file itself stays (it
// names the last writer); removing it would race with a writer taking it.
//
// Resuming picks the newest complete checkpoint, removes the unfinished
// ".tmp-" folders a killed writer left, and cuts log.jsonl back to the
// checkpoint's step, so the resumed run appends where that checkpoint was
// taken. Checkpoints carry the CPU and CUDA default generators' states (hex
// in state.json: "cpu_rng", "cuda_rng"), so random draws continue bit for bit.
#ifndef ETHEAD_TRAIN_RUN_FOLDER_H_
#define ETHEAD_TRAIN_RUN_FOLDER_H_

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/io/checkpoint.h"

namespace ethead::io {
class EventWriter;  // ethead/io/tensorboard.h
}  // namespace ethead::io

namespace ethead::train {

// The largest batch every trainer accepts (train.batch, val_batch, a
// pre-training batch): 64 times the paper's 64, past what one GPU holds for
// these models. A larger value is a typing error ("1e12") that would allocate
// until the kernel stops the process; Validate refuses it by name.
inline constexpr int64_t kMaxBatch = 4096;

// True for LibTorch's allocation failures: the CPU allocator's "can't
// allocate memory" and CUDA's "out of memory".
bool IsOutOfMemory(const std::exception& e);

// An ethead::Error for an allocation failure: `context` (what ran, on which
// inputs, with which batch), what the allocator said (its first line), and
// what to lower.
[[noreturn]] void ThrowOutOfMemory(const std::string& context, const std::exception& e);

// Runs fn(); an allocation failure inside it becomes ThrowOutOfMemory(context()),
// other errors pass unchanged. `context` is called only on failure.
template <typename Fn, typename Context>
auto GuardMemory(Fn&& fn, Context&& context) -> decltype(fn()) {
  try {
    return fn();
  } catch (const std::bad_alloc& e) {
    ThrowOutOfMemory(context(), e);
  } catch (const std::exception& e) {
    if (!IsOutOfMemory(e)) throw;
    ThrowOutOfMemory(context(), e);
  }
}

// Logging, checkpoints and validation fall due every `every` steps and at
// the run's last step.
inline bool Due(int64_t step, int64_t every, int64_t last) {
  return step % every == 0 || step == last;
}

// The training steps since the last log record, as every trainer's loop keeps
// them: per-step scalars summed on their device (float64; no host
// synchronisation until Means), the number of steps, and the wall time of the
// steps alone (Exclude takes checkpoints and validation out of it).
class StepWindow {
 public:
  using Terms = std::vector<std::pair<std::string, at::Tensor>>;
  StepWindow() { Reset(); }
  // One step's scalars (0-dim tensors), detached; the first step of a window
  // fixes the names and their order, later steps must give the same.
  void Add(const Terms& terms);
  int64_t steps() const { return steps_; }
  // The mean of every term over the window, by name, in the order added (one
  // device-to-host copy). `reduce`, when given, maps the stacked sums (terms,)
  // before the copy: a data-parallel loop's mean over the processes.
  std::vector<std::pair<std::string, double>> Means(
      const std::function<at::Tensor(const at::Tensor&)>& reduce = {}) const;
  double StepsPerSecond() const;
  // Runs fn without counting its time as training time.
  template <typename Fn>
  void Exclude(Fn&& fn) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    start_ += std::chrono::steady_clock::now() - t0;
  }
  void Reset();  // after a log record: an empty window starting now

 private:
  std::vector<std::string> names_;
  std::vector<at::Tensor> sums_;
  int64_t steps_ = 0;
  std::chrono::steady_clock::time_point start_;
};

class RunFolder {
 public:
  // Opens `dir` for a run. `writer`: this process writes the folder (rank 0
  // of a distributed run; the other ranks only read checkpoints) and takes
  // its lock, creating the folder if needed. `resume`: the folder must hold
  // a checkpoint (resume_from() is the newest); otherwise it must hold none.
  // Throws naming the folder when these fail or another writer holds it.
  RunFolder(std::string dir, bool resume, bool writer);
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::string& dir() const { return dir_; }
  bool writer() const { return writer_; }
  // The checkpoint folder to resume from; "" for a fresh run.
  const std::string& resume_from() const { return resume_from_; }

  // A fresh run: writes config.json, removes an old log.jsonl and starts the
  // event file with a session start at step 0.
  void Start(const Json& config);
  // Appends one record to log.jsonl (flushed; a no-op for non-writers), and
  // its numbers as TensorBoard scalars "<type>/<key>" at its step to the run's
  // event file (io/tensorboard.h), so `tensorboard --logdir <runs>` shows it.
  void Log(const Json& record);
  // Adds this start's provenance (train/provenance.h) to <run>/provenance.json
  // {"starts": [...]}: the first of a fresh run, appended on a resume.
  void RecordStart(const Json& provenance);
  // Drops the log records with "step" > `step` and lines cut by a kill; the
  // event file gets a session start at step + 1, so TensorBoard drops the
  // earlier files' scalars after `step` too.
  void TruncateLog(int64_t step);

  // Writes `ckpt` as checkpoints/step_<step> with the generators' states
  // added to its state (for `device` too when it is CUDA), then removes the
  // oldest checkpoints beyond `keep`. Returns the folder ("" for non-writers).
  std::string SaveCheckpoint(int64_t step, io::Checkpoint ckpt, c10::Device device, int64_t keep);
  // Sets the default generators (CPU, and `device` when it is CUDA) from a
  // checkpoint's state.json object; errors name `origin` (its state.json).
  static void RestoreRng(const Json& state, c10::Device device, const std::string& origin);
  // The "cpu_rng" (and "cuda_rng" on CUDA) entries of a checkpoint state.
  static Json RngState(c10::Device device);

 private:
  void Open(bool resume);
  void Lock();

  std::string dir_;
  bool writer_;
  std::unique_ptr<io::EventWriter> events_;  // the writer's; its file made on the first event
  std::string resume_from_;
  int lock_fd_ = -1;
};

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_RUN_FOLDER_H_
