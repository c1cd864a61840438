#include "ethead/train/pretrain.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <unordered_set>

#include "ethead/av/av_cache.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/io/checkpoint.h"
#include "ethead/mase/self_distillation.h"
#include "ethead/train/autocast.h"
#include "ethead/train/loop.h"

namespace ethead::train {
namespace fs = std::filesystem;

OptimizerConfig PretrainLoopConfig::DefaultOptimizer() {
  OptimizerConfig o;
  o.lr = 1e-4;
  o.weight_decay = 0.04;
  o.warmup_steps = 10000;
  o.schedule = "cosine";
  o.grad_clip = 3.0;
  o.no_decay_bias_and_norm = true;  // DINO's parameter groups
  return o;
}

void PretrainLoopConfig::Validate() const { LoopConfig::Validate(); }

namespace {

// The statistics of a step, in log order; all device scalars.
std::vector<std::pair<const char*, at::Tensor>> StepTerms(const mase::MaseStepOutput& o) {
  return {{"loss", o.loss},
          {"reg", o.reg},
          {"cls", o.cls},
          {"prosody", o.prosody},
          {"teacher_entropy", o.teacher_entropy},
          {"centre_norm", o.centre_norm},
          {"prototypes_used", o.prototypes_used},
          {"audio_masked_fraction", o.audio_masked_fraction},
          {"visual_ratio", o.visual_ratio},
          {"student_dropped", o.student_dropped}};
}

class PretrainTask : public TrainingTask {
 public:
  PretrainTask(PretrainConfig config, PretrainOptions options)
      : cfg_(std::move(config)), opt_(std::move(options)) {}

  const char* name() const override { return "pretrain"; }
  const LoopConfig& loop() const override { return cfg_.train; }
  std::string InputsDescription() const override { return "cache '" + opt_.data + "'"; }
  std::vector<std::pair<std::string, std::string>> Inputs() const override {
    return {{"data", opt_.data}};
  }
  // The cache, checked against the config, before the run folder is touched.
  void LoadInputs(const Process& process) override;
  void Build(const Process& process, const std::string& resume_from, const Json& saved) override;
  std::vector<std::pair<std::string, at::Tensor>> Parameters() override { return params_; }
  Json RunConfigJson() const override { return ToJson(cfg_); }
  StepResult Step(int64_t step) override;
  void AfterUpdate(int64_t step) override;
  io::TensorMap State() const override { return model_->State(); }
  void LoadState(const io::TensorMap& state, const std::string& source) override {
    model_->LoadState(state, source);
  }
  Json ExtraState() const override { return {{"sampler", sampler_->State()}}; }
  void SetExtraState(const Json& state, const std::string& origin) override {
    ETHEAD_CHECK(state.contains("sampler"), "'", origin, "' lacks sampler");
    sampler_->SetState(state["sampler"]);
  }
  Json LogFields(const Means& m, double steps_per_s) const override;
  std::string Status(const Means& m, double lr) const override;

 private:
  // A host batch on the device (pinned and copied without blocking on CUDA).
  at::Tensor Dev(const at::Tensor& t) const {
    return device_.is_cuda() ? t.pin_memory().to(device_, /*non_blocking=*/true) : t;
  }

  PretrainConfig cfg_;
  PretrainOptions opt_;
  const Process* process_ = nullptr;
  c10::Device device_{c10::kCPU};
  std::unique_ptr<av::AvCache> cache_;
  std::unique_ptr<av::AvWindowSampler> sampler_;
  mase::SelfDistillation model_{nullptr};
  std::vector<std::pair<std::string, at::Tensor>> params_;
};

void PretrainTask::LoadInputs(const Process&) {
  cache_ = std::make_unique<av::AvCache>(av::AvCache::Open(opt_.data));
  // Audio-MAE normalises the log-Mel by the dataset's statistics.
  auto& a = cfg_.model.audio;
  if (!a.mel_mean) a.mel_mean = cache_->mel_mean();
  if (!a.mel_std) a.mel_std = cache_->mel_std();
  ETHEAD_CHECK(cache_->face_size() == cfg_.model.visual.image_size, "cache '", opt_.data,
               "' holds ", cache_->face_size(),
               " px faces, the config's model.visual.image_size is ", cfg_.model.visual.image_size,
               ": prepare the cache with --face-size ", cfg_.model.visual.image_size,
               " or change the config");
  // The model's front end must be the cache's: the same Mel bands mean the same thing.
  const Json& index = cache_->index();
  if (index.contains("front_end") && index["front_end"].contains("mel"))
    ETHEAD_CHECK(index["front_end"]["mel"] == ToJson(a.mel), "cache '", opt_.data,
                 "' was made with the log-Mel front end ", index["front_end"]["mel"].dump(),
                 ", the config's model.audio.mel is ", ToJson(a.mel).dump());
  ETHEAD_CHECK(cache_->n_mels() == a.mel.n_mels, "cache '", opt_.data, "' holds ", cache_->n_mels(),
               " Mel bands, the config's model.audio.mel.n_mels is ", a.mel.n_mels);
}

void PretrainTask::Build(const Process& process, const std::string& resume_from,
                         const Json& saved) {
  process_ = &process;
  device_ = process.device;
  if (!resume_from.empty()) {
    // The model is the run's; the loop settings may change (e.g. more steps).
    const std::string file = (fs::path(resume_from) / "config.json").string();
    const PretrainConfig old = WithContext("checkpoint '" + resume_from + "' config.json",
                                           [&] { return FromJson<PretrainConfig>(saved); });
    ETHEAD_CHECK(ToJson(cfg_.model) == ToJson(old.model),
                 "--resume: the config's model differs from the run's (", file,
                 "); resume with the run's own config: ethead pretrain --resume --config ",
                 (fs::path(opt_.output) / "config.json").string());
  }
  cfg_.model.Validate();
  SeedEverything(static_cast<uint64_t>(cfg_.train.seed));  // initial weights from the run's seed
  model_ = mase::SelfDistillation(cfg_.model);
  model_->to(device_);
  model_->train();
  // The optimiser owns the student side, under the module's parameter names.
  std::unordered_set<const void*> student;
  for (const auto& p : model_->StudentParameters()) student.insert(p.unsafeGetTensorImpl());
  for (const auto& p : model_->named_parameters())
    if (student.count(p.value().unsafeGetTensorImpl())) params_.emplace_back(p.key(), p.value());
  ETHEAD_CHECK(params_.size() == student.size(), "pretrain: ", student.size() - params_.size(),
               " student parameters are not parameters of the module");
  // Each process draws its rows of the global batch (AvWindowSampler's
  // interleaving, which mase::BatchShard follows).
  sampler_ = std::make_unique<av::AvWindowSampler>(
      *cache_, cfg_.model.window_frames, cfg_.train.batch / process.world,
      static_cast<uint64_t>(cfg_.train.seed), process.rank, process.world);
  spdlog::info("pre-training on {} clips of '{}' ({} steps of {} windows, {})",
               cache_->clips().size(), opt_.data, cfg_.train.steps, cfg_.train.batch,
               device_.str());
}

StepResult PretrainTask::Step(int64_t step) {
  const av::AvWindowBatch cpu = sampler_->Next();
  mase::MaseBatch batch;
  batch.mel = Dev(cpu.mel);
  batch.saliency = Dev(cpu.saliency);
  batch.frames = Dev(cpu.frames);
  batch.shard = {process_->rank, process_->world};
  mase::MaseStepOutput o;
  {
    Autocast ac(cfg_.train.bf16 && device_.is_cuda());
    o = model_->Forward(batch, step, cfg_.train.steps);
  }
  StepResult r;
  r.loss = o.loss;
  for (const auto& [name, t] : StepTerms(o)) r.terms.emplace_back(name, t);
  return r;
}

void PretrainTask::AfterUpdate(int64_t step) {
  // DINO's centre follows the mean teacher output of the global batch: the
  // mean of the processes' equal-sized shards' means.
  if (process_->world > 1 && model_->batch_centre.defined())
    model_->batch_centre = process_->Sum(model_->batch_centre) / double(process_->world);
  model_->UpdateTeacher(step, cfg_.train.steps);
}

// m: StepTerms' order (the loss terms first, then the statistics).
Json PretrainTask::LogFields(const Means& m, double steps_per_s) const {
  Json j = {{"loss",
             {{"total", m[0].second},
              {"reg", m[1].second},
              {"cls", m[2].second},
              {"prosody", m[3].second}}},
            {"clips_per_s", steps_per_s * cfg_.train.batch}};
  for (size_t i = 4; i < m.size(); ++i) j[m[i].first] = m[i].second;
  return j;
}

std::string PretrainTask::Status(const Means& m, double lr) const {
  char status[128];
  std::snprintf(status, sizeof status, "loss %.4g (reg %.3g cls %.3g) lr %.2g", m[0].second,
                m[1].second, m[2].second, lr);
  return status;
}

}  // namespace

RunResult Pretrain(const PretrainConfig& config, const PretrainOptions& options) {
  ETHEAD_CHECK(!options.data.empty(), "pretrain: no --data cache");
  ETHEAD_CHECK(!options.output.empty(), "pretrain: no --output run folder");
  // Before the run folder exists: a bad --data leaves nothing behind.
  ETHEAD_CHECK(std::filesystem::is_directory(options.data), "cache folder '", options.data,
               "' does not exist");
  PretrainTask task(config, options);
  return RunTraining(task, options);
}

}  // namespace ethead::train
