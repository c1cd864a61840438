#include "ethead/train/pretrain.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <unordered_set>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/data/av_cache.h"
#include "ethead/io/checkpoint.h"
#include "ethead/mase/self_distillation.h"
#include "ethead/train/autocast.h"
#include "ethead/train/run_folder.h"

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

void PretrainLoopConfig::Validate() const {
  ETHEAD_CHECK(steps >= 1, "steps: must be >= 1, got ", steps);
  ETHEAD_CHECK(batch >= 1 && batch <= kMaxBatch, "batch: must be in [1, ", kMaxBatch, "], got ",
               batch);
  ETHEAD_CHECK(log_every >= 1, "log_every: must be >= 1, got ", log_every);
  ETHEAD_CHECK(checkpoint_every >= 1, "checkpoint_every: must be >= 1, got ", checkpoint_every);
  ETHEAD_CHECK(keep_checkpoints >= 1, "keep_checkpoints: must be >= 1, got ", keep_checkpoints);
  ParseDevice(device);
}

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

class PretrainRun {
 public:
  PretrainRun(PretrainConfig config, PretrainOptions options)
      : cfg_(std::move(config)), opt_(std::move(options)) {}
  PretrainResult Go();

 private:
  void Prepare();
  void SaveCheckpoint();
  void Restore(const std::string& dir);
  // A host batch on the device (pinned and copied without blocking on CUDA).
  at::Tensor Dev(const at::Tensor& t) const {
    return device_.is_cuda() ? t.pin_memory().to(device_, /*non_blocking=*/true) : t;
  }

  PretrainConfig cfg_;
  PretrainOptions opt_;
  c10::Device device_{c10::kCPU};
  std::unique_ptr<RunFolder> folder_;
  std::unique_ptr<data::AvCache> cache_;
  std::unique_ptr<data::AvWindowSampler> sampler_;
  mase::SelfDistillation model_{nullptr};
  std::unique_ptr<AdamW> optim_;
  int64_t step_ = 0;
  std::string last_checkpoint_;
};

void PretrainRun::Prepare() {
  device_ = ParseDevice(cfg_.train.device);
  folder_ = std::make_unique<RunFolder>(opt_.output, opt_.resume, /*writer=*/true);
  cache_ = std::make_unique<data::AvCache>(data::AvCache::Open(opt_.data));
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
  const std::string resume_from = folder_->resume_from();
  if (!resume_from.empty()) {
    // The model is the run's; the loop settings may change (e.g. more steps).
    const std::string file = (fs::path(resume_from) / "config.json").string();
    const PretrainConfig old = WithContext("checkpoint '" + resume_from + "' config.json", [&] {
      return FromJson<PretrainConfig>(LoadJsonFile(file));
    });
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
  std::vector<std::pair<std::string, at::Tensor>> params;
  for (const auto& p : model_->named_parameters())
    if (student.count(p.value().unsafeGetTensorImpl())) params.emplace_back(p.key(), p.value());
  ETHEAD_CHECK(params.size() == student.size(), "pretrain: ", student.size() - params.size(),
               " student parameters are not parameters of the module");
  optim_ = std::make_unique<AdamW>(params, cfg_.train.optimizer);
  sampler_ = std::make_unique<data::AvWindowSampler>(
      *cache_, cfg_.model.window_frames, cfg_.train.batch, static_cast<uint64_t>(cfg_.train.seed));
  if (!resume_from.empty())
    Restore(resume_from);
  else
    folder_->Start(ToJson(cfg_));
  spdlog::info("pre-training on {} clips of '{}' ({} steps of {} windows, {})",
               cache_->clips().size(), opt_.data, cfg_.train.steps, cfg_.train.batch,
               device_.str());
}

void PretrainRun::SaveCheckpoint() {
  io::Checkpoint ck;
  ck.model = model_->State();
  ck.optimizer = optim_->StateTensors();
  ck.config = ToJson(cfg_);
  ck.state = {
      {"step", step_}, {"optimizer_steps", optim_->steps()}, {"sampler", sampler_->State()}};
  last_checkpoint_ =
      folder_->SaveCheckpoint(step_, std::move(ck), device_, cfg_.train.keep_checkpoints);
}

void PretrainRun::Restore(const std::string& dir) {
  const io::Checkpoint ck = io::LoadCheckpoint(dir, /*with_optimizer=*/true);
  model_->LoadState(ck.model, dir + "/model.safetensors");
  ETHEAD_CHECK(ck.state.contains("step") && ck.state.contains("sampler") &&
                   ck.state.contains("optimizer_steps"),
               "checkpoint '", dir, "': state.json lacks step, optimizer_steps or sampler");
  step_ = ck.state["step"].get<int64_t>();
  optim_->LoadState(ck.optimizer, ck.state["optimizer_steps"].get<int64_t>(),
                    dir + "/optimizer.safetensors");
  sampler_->SetState(ck.state["sampler"]);
  RunFolder::RestoreRng(ck.state, device_, dir + "/state.json");
  last_checkpoint_ = dir;
  folder_->TruncateLog(step_);
  spdlog::info("resumed '{}' at step {}", dir, step_);
}

PretrainResult PretrainRun::Go() {
  Prepare();
  PretrainResult result;
  result.start_step = step_;
  const auto& tc = cfg_.train;
  Progress progress("pretrain", tc.steps - step_, "steps");
  StepWindow window;
  Json last = Json::object();
  while (step_ < tc.steps) {
    const double lr = LearningRate(tc.optimizer, step_ + 1, tc.steps);
    at::Tensor grad_norm;
    const mase::MaseStepOutput out = GuardMemory(
        [&] {
          const data::AvWindowBatch cpu = sampler_->Next();
          mase::MaseBatch batch;
          batch.mel = Dev(cpu.mel);
          batch.saliency = Dev(cpu.saliency);
          batch.frames = Dev(cpu.frames);
          mase::MaseStepOutput o;
          {
            Autocast ac(tc.bf16 && device_.is_cuda());
            o = model_->Forward(batch, step_, tc.steps);
          }
          o.loss.backward();
          grad_norm = optim_->ClipGradients();
          optim_->Step(lr);
          optim_->ZeroGrad();
          model_->UpdateTeacher(step_, tc.steps);
          return o;
        },
        [&] {
          return "pretrain step " + std::to_string(step_ + 1) + " of run '" + opt_.output +
                 "' (train.batch = " + std::to_string(tc.batch) + ", cache '" + opt_.data + "')";
        });
    ++step_;
    StepWindow::Terms terms;
    for (const auto& [name, t] : StepTerms(out)) terms.emplace_back(name, t);
    terms.emplace_back("grad_norm", grad_norm);
    window.Add(terms);
    progress.Advance();
    if (Due(step_, tc.log_every, tc.steps)) {
      const double rate = window.StepsPerSecond();
      const auto m = window.Means();  // StepTerms order, then the gradient norm
      last = {{"type", "train"},
              {"step", step_},
              {"lr", lr},
              {"loss",
               {{"total", m[0].second},
                {"reg", m[1].second},
                {"cls", m[2].second},
                {"prosody", m[3].second}}},
              {"steps_per_s", rate},
              {"clips_per_s", rate * tc.batch}};
      for (size_t i = 4; i < m.size(); ++i) last[m[i].first] = m[i].second;
      if (device_.is_cuda()) last["peak_gpu_mib"] = PeakCudaMemoryMiB(device_);
      folder_->Log(last);
      char status[128];
      std::snprintf(status, sizeof status, "loss %.4g (reg %.3g cls %.3g) lr %.2g", m[0].second,
                    m[1].second, m[2].second, lr);
      progress.SetStatus(status);
      window.Reset();
    }
    // clips_per_s counts training steps alone: the checkpoint's time is excluded.
    if (Due(step_, tc.checkpoint_every, tc.steps)) window.Exclude([&] { SaveCheckpoint(); });
  }
  progress.Finish();
  if (last_checkpoint_.empty()) SaveCheckpoint();
  result.final_step = step_;
  result.last_train = last;
  result.checkpoint = last_checkpoint_;
  return result;
}

}  // namespace

PretrainResult Pretrain(const PretrainConfig& config, const PretrainOptions& options) {
  ETHEAD_CHECK(!options.data.empty(), "pretrain: no --data cache");
  ETHEAD_CHECK(!options.output.empty(), "pretrain: no --output run folder");
  // Before the run folder exists: a bad --data leaves nothing behind.
  ETHEAD_CHECK(std::filesystem::is_directory(options.data), "cache folder '", options.data,
               "' does not exist");
  PretrainRun run(config, options);
  return run.Go();
}

}  // namespace ethead::train
