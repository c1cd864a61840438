#include "ethead/train/loop.h"

#include <ATen/ATen.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/train/distributed.h"
#include "ethead/train/provenance.h"

namespace ethead::train {
namespace fs = std::filesystem;

void LoopConfig::Validate(int64_t min_batch, const char* why) const {
  ETHEAD_CHECK(steps >= 1, "steps: must be >= 1, got ", steps);
  ETHEAD_CHECK(batch >= min_batch && batch <= kMaxBatch, "batch: must be in [", min_batch, ", ",
               kMaxBatch, "]", why, ", got ", batch);
  ETHEAD_CHECK(log_every >= 1, "log_every: must be >= 1, got ", log_every);
  ETHEAD_CHECK(checkpoint_every >= 1, "checkpoint_every: must be >= 1, got ", checkpoint_every);
  ETHEAD_CHECK(keep_checkpoints >= 1, "keep_checkpoints: must be >= 1, got ", keep_checkpoints);
  ParseDevice(device);
}

at::Tensor Process::Sum(const at::Tensor& t) const { return group ? group->AllReduceSum(t) : t; }

at::Tensor Process::Gather(const at::Tensor& local) const {
  if (!group) return local.detach();
  // A sum of zero-padded shards: exact, and one collective both backends have.
  std::vector<int64_t> shape(local.sizes().begin(), local.sizes().end());
  const int64_t n = shape[0];
  shape[0] = n * world;
  at::Tensor full = at::zeros(shape, local.options().requires_grad(false));
  full.narrow(0, rank * n, n).copy_(local.detach());
  return group->AllReduceSum(full);
}

void TrainingTask::Log(const Json& record) const {
  if (folder_) folder_->Log(record);
}

class Loop {
 public:
  Loop(TrainingTask& task, RunOptions options) : task_(task), opt_(std::move(options)) {}
  RunResult Go();

 private:
  void SetUpProcess();
  void Prepare();
  void SaveCheckpoint();
  void Restore(const std::string& dir);
  Json LogRecord(Means means, double steps_per_s, double lr) const;

  TrainingTask& task_;
  RunOptions opt_;
  Process process_;
  std::unique_ptr<Distributed> group_;
  std::unique_ptr<RunFolder> folder_;
  std::vector<std::pair<std::string, at::Tensor>> params_;
  std::unique_ptr<AdamW> optim_;
  StepWindow window_;
  int64_t step_ = 0;
  std::string last_checkpoint_;
  Json provenance_;  // this start's (train/provenance.h)
};

void Loop::SetUpProcess() {
  const LoopConfig& lc = task_.loop();
  process_.device = ParseDevice(lc.device);
  if (opt_.distributed) {
    const DistributedEnv env = DistributedEnv::FromEnvironment();
    process_.device = Distributed::ProcessDevice(lc.device, env);
    group_ = std::make_unique<Distributed>(env, process_.device);
    process_.rank = env.rank;
    process_.world = env.world;
    process_.group = group_.get();
  }
  ETHEAD_CHECK(lc.batch % process_.world == 0, "train.batch ", lc.batch, " does not split over ",
               process_.world, " processes");
}

void Loop::Prepare() {
  SetUpProcess();
  task_.LoadInputs(process_);
  folder_ = std::make_unique<RunFolder>(opt_.output, opt_.resume, process_.lead());
  task_.folder_ = process_.lead() ? folder_.get() : nullptr;
  const std::string& resume_from = folder_->resume_from();
  Json saved;
  if (!resume_from.empty()) saved = LoadJsonFile((fs::path(resume_from) / "config.json").string());
  task_.Build(process_, resume_from, saved);
  params_ = task_.Parameters();
  optim_ = std::make_unique<AdamW>(params_, task_.loop().optimizer);
  if (!resume_from.empty())
    Restore(resume_from);
  else
    folder_->Start(task_.RunConfigJson());
  if (process_.lead()) {
    provenance_ = MakeProvenance(task_.name(), task_.RunConfigJson(), process_.device,
                                 process_.world, task_.Inputs());
    folder_->RecordStart(provenance_);
  }
  if (group_) group_->Broadcast(params_);  // every rank starts from rank 0's weights
}

void Loop::SaveCheckpoint() {
  if (!process_.lead()) return;
  io::Checkpoint ck;
  ck.model = task_.State();
  ck.optimizer = optim_->StateTensors();
  ck.config = task_.CheckpointConfigJson();
  ck.state = task_.ExtraState();
  ck.state["step"] = step_;
  ck.state["optimizer_steps"] = optim_->steps();
  ck.provenance = provenance_;
  ck.provenance["step"] = step_;
  last_checkpoint_ =
      folder_->SaveCheckpoint(step_, std::move(ck), process_.device, task_.loop().keep_checkpoints);
}

void Loop::Restore(const std::string& dir) {
  const io::Checkpoint ck = io::LoadCheckpoint(dir, /*with_optimizer=*/true);
  task_.LoadState(ck.model, dir + "/model.safetensors");
  ETHEAD_CHECK(ck.state.contains("step") && ck.state.contains("optimizer_steps"), "checkpoint '",
               dir, "': state.json lacks step or optimizer_steps");
  step_ = ck.state["step"].get<int64_t>();
  optim_->LoadState(ck.optimizer, ck.state["optimizer_steps"].get<int64_t>(),
                    dir + "/optimizer.safetensors");
  task_.SetExtraState(ck.state, dir + "/state.json");
  RunFolder::RestoreRng(ck.state, process_.device, dir + "/state.json");
  last_checkpoint_ = dir;
  // The log continues where the checkpoint was taken: later records go.
  folder_->TruncateLog(step_);
  spdlog::info("resumed '{}' at step {}", dir, step_);
}

Json Loop::LogRecord(Means means, double rate, double lr) const {
  const double grad = means.back().second;  // the loop's own last term
  means.pop_back();
  Json record = task_.LogFields(means, rate);
  record["type"] = "train";
  record["step"] = step_;
  record["lr"] = lr;
  record["grad_norm"] = grad;
  record["steps_per_s"] = rate;
  if (process_.device.is_cuda()) record["peak_gpu_mib"] = PeakCudaMemoryMiB(process_.device);
  return record;
}

RunResult Loop::Go() {
  Prepare();
  RunResult result;
  result.start_step = step_;
  result.rank = process_.rank;
  const LoopConfig& lc = task_.loop();
  const int64_t validate_every = task_.validate_every();
  Progress progress(task_.name(), lc.steps - step_, "steps");
  bool validated = false;
  while (step_ < lc.steps) {
    const double lr = LearningRate(lc.optimizer, step_ + 1, lc.steps);
    at::Tensor grad_norm;
    StepResult out = GuardMemory(
        [&] {
          StepResult r = task_.Step(step_);
          r.loss.backward();
          if (group_) group_->AllReduceGradients(params_);
          grad_norm = optim_->ClipGradients();
          optim_->Step(lr);
          optim_->ZeroGrad();
          task_.AfterUpdate(step_);
          return r;
        },
        [&] {
          return std::string(task_.name()) + " step " + std::to_string(step_ + 1) + " of run '" +
                 opt_.output + "' (train.batch = " + std::to_string(lc.batch) + ", " +
                 task_.InputsDescription() + ")";
        });
    ++step_;
    out.terms.emplace_back("grad_norm", grad_norm);
    window_.Add(out.terms);
    progress.Advance();
    if (Due(step_, lc.log_every, lc.steps)) {
      // One device-to-host copy; over N processes, the mean of their means
      // (each holds the statistics of its shard).
      const Means means = process_.world > 1 ? window_.Means([this](const at::Tensor& t) {
        return process_.Sum(t) / double(process_.world);
      })
                                             : window_.Means();
      result.last_train = LogRecord(means, window_.StepsPerSecond(), lr);
      task_.Log(result.last_train);
      progress.SetStatus(task_.Status(means, lr));
      window_.Reset();
    }
    const bool checkpoint = Due(step_, lc.checkpoint_every, lc.steps);
    const bool validate =
        validate_every > 0 && process_.lead() && Due(step_, validate_every, lc.steps);
    // steps_per_s counts training steps alone: checkpoints and validation are excluded.
    if (checkpoint || validate)
      window_.Exclude([&] {
        if (checkpoint) SaveCheckpoint();
        if (validate) {
          Json v = task_.Validate(step_);
          if (!v.empty()) result.last_val = std::move(v);
          validated = true;
        }
      });
  }
  progress.Finish();
  if (last_checkpoint_.empty()) SaveCheckpoint();
  if (validate_every > 0 && process_.lead() && !validated) {
    Json v = task_.Validate(step_);
    if (!v.empty()) result.last_val = std::move(v);
  }
  result.final_step = step_;
  result.checkpoint = last_checkpoint_;
  return result;
}

RunResult RunTraining(TrainingTask& task, const RunOptions& options) {
  ETHEAD_CHECK(!options.output.empty(), task.name(), ": no --output run folder");
  Loop loop(task, options);
  return loop.Go();
}

}  // namespace ethead::train
