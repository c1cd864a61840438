#include "ethead/train/trainer.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>
#include <c10/core/InferenceMode.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "ethead/backbones/embed.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/flame/rotations.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/metrics/flame_skinner.h"
#include "ethead/train/autocast.h"
#include "ethead/train/loop.h"
#include "ethead/train/run_folder.h"

namespace ethead::train {
namespace fs = std::filesystem;

void TrainLoopConfig::Validate() const {
  LoopConfig::Validate();
  ETHEAD_CHECK(head_condition == "gt" || head_condition == "pred",
               "head_condition: \"gt\" or \"pred\", got \"", head_condition, "\"");
  ETHEAD_CHECK(backbones == "frozen" || backbones == "finetune",
               "backbones: \"frozen\" or \"finetune\", got \"", backbones, "\"");
  ETHEAD_CHECK(emotion2vec_blocks >= 0, "emotion2vec_blocks: must be >= 0, got ",
               emotion2vec_blocks);
  ETHEAD_CHECK(validate_every >= 1, "validate_every: must be >= 1, got ", validate_every);
  ETHEAD_CHECK(val_clips >= 0, "val_clips: must be >= 0, got ", val_clips);
  ETHEAD_CHECK(val_batch >= 1 && val_batch <= kMaxBatch, "val_batch: must be in [1, ", kMaxBatch,
               "], got ", val_batch);
}

void OutputSupervisionConfig::Validate() const {
  ETHEAD_CHECK(std::isfinite(lambda_emo) && lambda_emo >= 0, "lambda_emo: must be >= 0, got ",
               lambda_emo);
  ETHEAD_CHECK(lambda_emo == 0 || !latent.empty(), "latent: lambda_emo ", lambda_emo,
               " enables L_emo, which needs a latent space (an `ethead train-latent` run folder)");
}

void RunConfig::Validate() const {
  ETHEAD_CHECK(!output_supervision.enabled() || model.features.uses_mase(),
               "model.features.mase_encoder: output_supervision.lambda_emo ",
               output_supervision.lambda_emo,
               " enables L_emo, whose E_sp is a MASE encoder: name its export folder "
               "(ethead export-encoder)");
}

at::Tensor EmoSupervisionLoss(const latent::LatentSpace& space, const model::MotionStats& stats,
                              const at::Tensor& face_pred, const at::Tensor& head_pred,
                              const at::Tensor& mase, int64_t window) {
  const int64_t l = face_pred.size(1);
  ETHEAD_CHECK(window >= 1 && window <= l && head_pred.size(1) == l && mase.defined() &&
                   mase.dim() == 3 && mase.size(1) == l,
               "L_emo: predictions (B, ", l, ", .) and MASE frames (B, ", l,
               ", D) expected, window ", window);
  const at::Tensor face = stats.DenormaliseFace(face_pred.narrow(1, l - window, window));
  const at::Tensor head = stats.DenormaliseHead(head_pred.narrow(1, l - window, window));
  return space.EmoLoss(mase.narrow(1, l - window, window).to(at::kFloat), face, head);
}

diffusion::SamplerConfig TrainLoopConfig::DefaultValSampler() {
  diffusion::SamplerConfig s;
  s.kind = "ddim";
  s.sampling_steps = 50;
  return s;
}

namespace {

metrics::SequenceSample Sample(const metrics::FlameSkinner& skin, const data::MotionClip& c,
                               const at::Tensor& exp, const at::Tensor& jaw,
                               const at::Tensor& neck) {
  return metrics::MakeSample(skin, c.name, c.emotion, {c.exp, c.jaw, c.neck}, {exp, jaw, neck},
                             c.shape);
}

Json MetricsRecord(const metrics::MetricsReport& r) {
  Json j = r.ToJson();
  return j.contains("all") ? j["all"] : j;
}

}  // namespace

metrics::MetricsReport EvaluateModel(model::TalkingHeadModel& model,
                                     const std::vector<data::MotionClip>& clips,
                                     const diffusion::SamplerConfig& sampler, uint64_t seed,
                                     int64_t batch, const flame::FlameModel& flame_model,
                                     const flame::FlameRegions& regions,
                                     const metrics::MetricsConfig& config) {
  c10::InferenceMode guard;
  auto& gen = model.generator();
  const bool was_training = gen->is_training();
  gen->eval();
  const metrics::FlameSkinner skin(flame_model);
  metrics::Evaluator ev(config, metrics::Regions::FromFlame(regions));
  for (size_t i = 0; i < clips.size(); i += batch) {
    const size_t j = std::min(clips.size(), i + static_cast<size_t>(batch));
    std::vector<model::UtteranceInputs> inputs;
    for (size_t k = i; k < j; ++k)
      inputs.push_back(
          {clips[k].content, clips[k].emotion_features, clips[k].shape, clips[k].enhancement});
    diffusion::SampleOptions so;
    so.seed = seed + i;
    const auto seqs = model.SampleSequences(inputs, sampler, so);
    for (size_t k = i; k < j; ++k) {
      const auto& s = seqs[k - i];
      ev.Add(Sample(skin, clips[k], s.exp, s.jaw, s.neck));
    }
  }
  if (was_training) gen->train();
  return ev.Finish();
}

metrics::MetricsReport EvaluateBaseline(const std::string& kind,
                                        const std::vector<data::MotionClip>& train,
                                        const std::vector<data::MotionClip>& clips,
                                        const flame::FlameModel& flame_model,
                                        const flame::FlameRegions& regions,
                                        const metrics::MetricsConfig& config) {
  ETHEAD_CHECK(kind == "mean" || kind == "zero", "baseline: \"mean\" or \"zero\", got ", kind);
  c10::InferenceMode guard;
  at::Tensor exp = at::zeros({flame::kNumExpression}), jaw = at::zeros({3}), neck = at::zeros({3});
  if (kind == "mean") {
    std::vector<at::Tensor> e, jw, nk;
    for (const auto& c : train) e.push_back(c.exp), jw.push_back(c.jaw), nk.push_back(c.neck);
    exp = at::cat(e).mean(0);
    jaw = at::cat(jw).mean(0);
    // The mean rotation: the normalised mean matrix's nearest rotation is
    // close enough for small head motion; use the mean axis-angle.
    neck = at::cat(nk).mean(0);
  }
  const metrics::FlameSkinner skin(flame_model);
  metrics::Evaluator ev(config, metrics::Regions::FromFlame(regions));
  for (const auto& c : clips) {
    const int64_t t = c.frames();
    ev.Add(Sample(skin, c, exp.expand({t, -1}).contiguous(), jaw.expand({t, -1}).contiguous(),
                  neck.expand({t, -1}).contiguous()));
  }
  return ev.Finish();
}

namespace {

class GeneratorTask : public TrainingTask {
 public:
  GeneratorTask(RunConfig config, TrainOptions options)
      : cfg_(std::move(config)), opt_(std::move(options)) {}

  const char* name() const override { return "train"; }
  const LoopConfig& loop() const override { return cfg_.train; }
  std::string InputsDescription() const override { return "data '" + opt_.data + "'"; }
  std::vector<std::pair<std::string, std::string>> Inputs() const override {
    return {{"data", opt_.data},
            {"val", opt_.val},
            {"cache", opt_.cache},
            {"val_cache", opt_.val_cache}};
  }
  // Checks a resumed run's config against the checkpoint's, loads the clips
  // and their features, then builds the model and the window sampler.
  void Build(const Process& process, const std::string& resume_from, const Json& saved) override;
  std::vector<std::pair<std::string, at::Tensor>> Parameters() override { return params_; }
  Json RunConfigJson() const override { return ToJson(cfg_); }
  StepResult Step(int64_t step) override;
  io::TensorMap State() const override;
  void LoadState(const io::TensorMap& state, const std::string& source) override;
  Json ExtraState() const override { return {{"sampler", sampler_->State()}}; }
  void SetExtraState(const Json& state, const std::string& origin) override;
  Json LogFields(const Means& means, double steps_per_s) const override;
  std::string Status(const Means& means, double lr) const override;
  int64_t validate_every() const override { return cfg_.train.validate_every; }
  Json Validate(int64_t step) override;

 private:
  void CheckResume(const std::string& resume_from, const Json& saved);
  void LoadData();
  void BuildModel();
  // One training step's losses: the window's speech features, the two
  // denoisers' predictions, the losses against the ground truth.
  diffusion::LossTerms Forward(const data::WindowBatch& b);
  std::pair<at::Tensor, at::Tensor> WindowSpeech(const data::WindowBatch& cpu,
                                                 const at::Tensor& first);
  // The latent space of L_emo, loaded and checked against the encoder.
  void LoadLatent();
  std::pair<at::Tensor, at::Tensor> Predict(const data::WindowBatch& cpu, const at::Tensor& face,
                                            const at::Tensor& head, const at::Tensor& content,
                                            const at::Tensor& emotion, const at::Tensor& shape,
                                            const at::Tensor& padding, const at::Tensor& first);
  diffusion::LossTerms Losses(const data::WindowBatch& cpu, const at::Tensor& face,
                              const at::Tensor& head, const at::Tensor& face_pred,
                              const at::Tensor& head_pred, const at::Tensor& shape,
                              const at::Tensor& padding, const at::Tensor& first);
  at::Tensor Dev(const at::Tensor& t) const { return t.to(device_, /*non_blocking=*/true); }

  RunConfig cfg_;
  TrainOptions opt_;
  const Process* process_ = nullptr;
  c10::Device device_{c10::kCPU};
  fs::path run_;
  std::unique_ptr<model::SpeechFeaturizer> featurizer_;
  // Fine-tuning: the featurizer's backbones with their checkpoint prefixes.
  std::vector<std::pair<backbones::Embedder*, std::string>> tuned_;
  std::vector<data::MotionClip> train_, val_;
  std::unique_ptr<model::TalkingHeadModel> model_;
  flame::FlameModel flame_cpu_, flame_dev_;
  flame::FlameRegions regions_;
  std::unique_ptr<data::WindowSampler> sampler_;
  std::unique_ptr<latent::LatentSpace> latent_;  // L_emo's, or null
  std::vector<std::pair<std::string, at::Tensor>> params_;
  bool baselines_logged_ = false;
};

void GeneratorTask::Build(const Process& process, const std::string& resume_from,
                          const Json& saved) {
  process_ = &process;
  device_ = process.device;
  run_ = opt_.output;
  if (!resume_from.empty()) CheckResume(resume_from, saved);
  LoadData();
  BuildModel();
}

void GeneratorTask::CheckResume(const std::string& resume_from, const Json& saved) {
  // The model and its losses are the run's; the loop settings (steps,
  // cadences) may change, e.g. to extend a finished run.
  const RunConfig old = WithContext("checkpoint '" + resume_from + "' config.json",
                                    [&] { return FromJson<RunConfig>(saved); });
  RunConfig mine = cfg_;
  mine.model.SetFeatureDims(old.model.face.content_dim, old.model.face.emotion_dim,
                            old.model.face.enhancement_dim);
  // The encoder's identity is filled in by the featurizer; the featurizer
  // checks the folder against the run's fingerprint (LoadData).
  mine.model.features.mase_fingerprint = old.model.features.mase_fingerprint;
  mine.model.features.mase_model = old.model.features.mase_model;
  ETHEAD_CHECK(ToJson(mine.model) == ToJson(old.model) &&
                   ToJson(mine.losses) == ToJson(old.losses) &&
                   ToJson(mine.output_supervision) == ToJson(old.output_supervision),
               "--resume: the config's model or losses differ from the run's (",
               (fs::path(resume_from) / "config.json").string(),
               "); resume with the run's own config: ethead train --resume --config ",
               (run_ / "config.json").string());
  cfg_.model = old.model;
}

void GeneratorTask::LoadData() {
  const int64_t resumed_enhancement = cfg_.model.face.enhancement_dim;
  featurizer_ = std::make_unique<model::SpeechFeaturizer>(cfg_.model.features, cfg_.train.device);
  cfg_.model.features = featurizer_->config();  // with the MASE encoder's identity
  if (opt_.resume && resumed_enhancement != featurizer_->enhancement_dim())
    throw Error("'" + cfg_.model.features.mase_encoder + "/config.json' key 'model.width': the " +
                "encoder gives " + std::to_string(featurizer_->enhancement_dim()) +
                "-wide enhancement features, the run was trained with " +
                std::to_string(resumed_enhancement));
  cfg_.model.SetFeatureDims(featurizer_->content_dim(), featurizer_->emotion_dim(),
                            featurizer_->enhancement_dim());
  cfg_.model.Validate();
  LoadLatent();

  const bool finetune = cfg_.train.backbones == "finetune";
  if (finetune) {
    ETHEAD_CHECK(cfg_.model.features.uses_backbones(),
                 "train.backbones \"finetune\" needs a backbone source (model.features.content "
                 "\"wavlm\" or emotion \"emotion2vec\"), got ",
                 cfg_.model.features.content, " + ", cfg_.model.features.emotion);
    ETHEAD_CHECK(opt_.cache.empty() && opt_.val_cache.empty(),
                 "train.backbones \"finetune\" computes the features in the loop: drop --cache");
    if (auto* e = featurizer_->content_backbone())
      tuned_.emplace_back(e, model::kContentBackbonePrefix);
    if (auto* e = featurizer_->emotion_backbone())
      tuned_.emplace_back(e, model::kEmotionBackbonePrefix);
    for (auto& [e, prefix] : tuned_) e->SetFineTuning(cfg_.train.emotion2vec_blocks);
  }
  data::LoadOptions lo;
  lo.cache = opt_.cache;
  lo.keep_audio = finetune;
  train_ = data::LoadClips(opt_.data, *featurizer_, lo);
  if (!opt_.val.empty()) {
    data::LoadOptions vo;
    vo.cache = opt_.val_cache;
    vo.keep_audio = finetune;
    val_ = data::LoadClips(opt_.val, *featurizer_, vo);
    if (cfg_.train.val_clips > 0 && static_cast<int64_t>(val_.size()) > cfg_.train.val_clips)
      val_.resize(cfg_.train.val_clips);
  }
  int64_t frames = 0;
  for (const auto& c : train_) frames += c.frames();
  spdlog::info("training on {} clips ({} frames, {:.1f} min) from '{}'; {} validation clips",
               train_.size(), frames, frames / 25.0 / 60.0, opt_.data, val_.size());

  flame_cpu_ = cfg_.model.flame.LoadModel();
  flame_dev_ = flame_cpu_.To(device_);
  regions_ = cfg_.model.flame.LoadRegions(flame_cpu_.num_vertices());
}

void GeneratorTask::LoadLatent() {
  const OutputSupervisionConfig& os = cfg_.output_supervision;
  if (!os.enabled()) return;
  const std::string& enc = cfg_.model.features.mase_encoder;
  ETHEAD_CHECK(!enc.empty(), "model.features.mase_encoder: L_emo (output_supervision.lambda_emo ",
               os.lambda_emo, ") needs the MASE export folder its latent space was trained with");
  latent_ = std::make_unique<latent::LatentSpace>(latent::LatentSpace::Load(os.latent, device_));
  const std::string src = "latent space '" + latent_->source() + "/config.json'";
  ETHEAD_CHECK(latent_->dim() == featurizer_->mase_dim(), src,
               " key 'model.speech_dim': ", latent_->dim(), ", but the MASE export '", enc,
               "/config.json' (key 'model.width') is ", featurizer_->mase_dim(), " wide");
  latent_->RequireEncoder(enc);
  ETHEAD_CHECK(latent_->face_dim() == cfg_.model.face_dim(), src,
               " key 'model.jaw_dims': its face ", "motion has ", latent_->face_dim(),
               " channels, the generators' (model.jaw_dims ", cfg_.model.jaw_dims, ") ",
               cfg_.model.face_dim());
  ETHEAD_CHECK(latent_->window() >= cfg_.model.window, src,
               " key 'model.window': ", latent_->window(),
               " frames, shorter than the generators' window ", cfg_.model.window);
  spdlog::info("L_emo: latent space '{}', lambda_emo {}", latent_->source(), os.lambda_emo);
}

void GeneratorTask::BuildModel() {
  model::MotionStats stats = data::ComputeMotionStats(train_, cfg_.model.jaw_dims);
  data::NormaliseFeatures(stats, train_);
  data::NormaliseFeatures(stats, val_);
  SeedEverything(static_cast<uint64_t>(cfg_.train.seed));  // initial weights from the run's seed
  model_ = std::make_unique<model::TalkingHeadModel>(cfg_.model, stats);
  model_->SetMaseEncoder(featurizer_->mase_encoder());  // stored with every checkpoint
  model_->To(device_);
  model_->generator()->train();
  for (const auto& p : model_->generator()->named_parameters())
    params_.emplace_back(p.key(), p.value());
  for (const auto& [e, prefix] : tuned_)
    for (auto& p : e->TrainableParameters(prefix)) params_.push_back(std::move(p));
  sampler_ = std::make_unique<data::WindowSampler>(
      train_, stats, cfg_.model.jaw_dims, cfg_.model.window, cfg_.model.prefix,
      cfg_.model.schedule.num_timesteps, static_cast<uint64_t>(cfg_.train.seed), process_->rank,
      process_->world);
}

diffusion::LossTerms GeneratorTask::Forward(const data::WindowBatch& cpu) {
  const at::Tensor face = Dev(cpu.face), head = Dev(cpu.head);
  const at::Tensor first = Dev(cpu.first).view({-1, 1, 1});
  const at::Tensor shape = Dev(cpu.shape), padding = Dev(cpu.padding);
  const auto [content, emotion] = WindowSpeech(cpu, first);
  at::Tensor face_pred, head_pred;
  std::tie(face_pred, head_pred) =
      Predict(cpu, face, head, content, emotion, shape, padding, first);
  return Losses(cpu, face, head, face_pred, head_pred, shape, padding, first);
}

std::pair<at::Tensor, at::Tensor> GeneratorTask::WindowSpeech(const data::WindowBatch& cpu,
                                                              const at::Tensor& first) {
  const int64_t tp = cfg_.model.prefix, tw = cfg_.model.window;
  at::Tensor content = Dev(cpu.content), emotion = Dev(cpu.emotion);
  if (tuned_.empty()) return {content, emotion};
  // Fine-tuning: the backbones see the audio of the window's L slots;
  // standardised like the cached features. A first window's prefix slots
  // repeat its first frame's emotion (the sampler's convention).
  ETHEAD_CHECK(cpu.audio.defined(), "fine-tuning: the window batch carries no audio");
  Autocast ac(cfg_.train.bf16 && device_.is_cuda());
  const at::Tensor audio = Dev(cpu.audio);
  const model::MotionStats& st = model_->stats();
  if (auto* e = featurizer_->content_backbone())
    content = st.NormaliseContent(e->Forward(audio, tp + tw).to(at::kFloat));
  if (auto* e = featurizer_->emotion_backbone()) {
    emotion = st.NormaliseEmotion(e->Forward(audio, tp + tw).to(at::kFloat));
    const at::Tensor in_prefix =
        at::arange(tp + tw, first.options().dtype(at::kLong)).view({1, -1, 1}) < tp;
    emotion = at::where(first.logical_and(in_prefix),
                        emotion.narrow(1, tp, 1).expand({-1, tp + tw, -1}), emotion);
  }
  return {content, emotion};
}

// The predictions span all L = T_p + T_w slots: the paper's losses run over
// frames -T_p .. T_w - 1, so velocity and acceleration also tie the first
// predicted frames to the prefix they continue (the window borders at
// inference). Returns the face and head predictions (B, L, D), float32.
std::pair<at::Tensor, at::Tensor> GeneratorTask::Predict(
    const data::WindowBatch& cpu, const at::Tensor& face, const at::Tensor& head,
    const at::Tensor& content, const at::Tensor& emotion, const at::Tensor& shape,
    const at::Tensor& padding, const at::Tensor& first) {
  const int64_t tp = cfg_.model.prefix, tw = cfg_.model.window;
  const at::Tensor timesteps = Dev(cpu.timesteps);
  const int64_t b = face.size(0);
  auto& gen = model_->generator();
  const auto& schedule = gen->schedule;
  auto inputs = [&](diffusion::Denoiser& net, const at::Tensor& motion, const at::Tensor& noise,
                    at::Tensor* x0_window, at::Tensor* prefix) {
    *prefix = at::where(first, net->StartMotion(b), motion.narrow(1, 0, tp));
    *x0_window = motion.narrow(1, tp, tw);
    const at::Tensor x_t = schedule.AddNoise(*x0_window, Dev(noise), timesteps);
    diffusion::DenoiserInputs in;
    in.motion = at::cat({*prefix, x_t}, 1);
    in.timesteps = timesteps;
    in.shape = shape;
    in.content = at::cat({at::where(first, net->StartContent(b), content.narrow(1, 0, tp)),
                          content.narrow(1, tp, tw)},
                         1);
    in.emotion = emotion;
    if (cpu.enhancement.defined()) in.enhancement = Dev(cpu.enhancement);
    in.padding = padding;
    return in;
  };
  at::Tensor face_x0, face_prefix, head_x0, head_prefix, face_pred, head_pred;
  {
    Autocast ac(cfg_.train.bf16 && device_.is_cuda());
    diffusion::DenoiserInputs fin = inputs(gen->face, face, cpu.face_noise, &face_x0, &face_prefix);
    face_pred = gen->face(fin);
    diffusion::DenoiserInputs hin = inputs(gen->head, head, cpu.head_noise, &head_x0, &head_prefix);
    const at::Tensor cond =
        cfg_.train.head_condition == "gt" ? face_x0 : face_pred.narrow(1, tp, tw).detach();
    hin.cond_motion = at::cat({face_prefix, cond}, 1);
    head_pred = gen->head(hin);
  }
  return {face_pred.to(at::kFloat), head_pred.to(at::kFloat)};
}

// L_base, L_FM and L_HM of the predictions. A first window's prefix (the
// learned start) has no ground truth and is masked out, as are padded frames.
diffusion::LossTerms GeneratorTask::Losses(const data::WindowBatch& cpu, const at::Tensor& face,
                                           const at::Tensor& head, const at::Tensor& face_pred,
                                           const at::Tensor& head_pred, const at::Tensor& shape,
                                           const at::Tensor& padding, const at::Tensor& first) {
  const int64_t tp = cfg_.model.prefix, tw = cfg_.model.window;
  // Vertices at zero head pose, metres, through the differentiable LBS.
  const model::FlameMotion pm = model_->ToFlame(face_pred, head_pred);
  flame::FlameParams pp, gp;
  pp.shape = gp.shape = shape;
  pp.expression = pm.exp;
  pp.jaw_pose = pm.jaw;
  at::Tensor gt_vertices;
  {
    at::NoGradGuard no_grad;
    gp.expression = Dev(cpu.exp);
    gp.jaw_pose = Dev(cpu.jaw);
    gt_vertices = flame_dev_.Forward(gp).vertices;
  }
  const at::Tensor pred_vertices = flame_dev_.Forward(pp).vertices;
  const at::Tensor r = flame::AxisAngleToMatrix(Dev(cpu.neck));
  const at::Tensor r_hat = flame::SixDToMatrix(model_->stats().DenormaliseHead(head_pred));
  const at::Tensor slot = at::arange(tp + tw, padding.options().dtype(at::kLong)).unsqueeze(0);
  const at::Tensor mask =
      padding.logical_not().logical_and((slot >= tp).logical_or(first.view({-1, 1}).logical_not()));
  std::map<std::string, std::pair<double, at::Tensor>> extra;
  if (latent_) {
    ETHEAD_CHECK(cpu.mase.defined(), "L_emo: the window batch carries no MASE frames");
    extra["emo"] = {
        cfg_.output_supervision.lambda_emo,
        EmoSupervisionLoss(*latent_, model_->stats(), face_pred, head_pred, Dev(cpu.mase), tw)};
  }
  diffusion::CountReducer reduce;
  if (process_->world > 1) {
    const double world = static_cast<double>(process_->world);
    reduce = [this, world](const at::Tensor& c) { return process_->Sum(c) / world; };
  }
  diffusion::LossTerms terms = diffusion::TalkingHeadLosses(
      at::cat({face, head}, -1), at::cat({face_pred, head_pred}, -1), gt_vertices, pred_vertices, r,
      r_hat, mask, cfg_.losses, extra, reduce);
  // Reference levels, not losses: the acceleration terms of the ground truth
  // of the same windows: the level the prediction's smoothness terms should
  // reach once it moves like the data.
  at::NoGradGuard no_grad;
  terms["ref_fm_acc"] = diffusion::AccelerationEnergy(gt_vertices, mask);
  terms["ref_hm_acc"] = diffusion::AccelerationEnergy(r, mask);
  // L_emo of the ground truth of the same windows: the level a prediction
  // that moves like the data reaches.
  if (latent_)
    terms["ref_emo"] = EmoSupervisionLoss(*latent_, model_->stats(), face, head, Dev(cpu.mase), tw);
  return terms;
}

io::TensorMap GeneratorTask::State() const {
  io::TensorMap m = model_->Tensors();
  for (const auto& [e, prefix] : tuned_) m.merge(e->State(prefix));
  return m;
}

void GeneratorTask::LoadState(const io::TensorMap& state, const std::string& source) {
  model_->LoadTensors(state, source);
  for (auto& [e, prefix] : tuned_) e->LoadState(state, prefix, source);
}

void GeneratorTask::SetExtraState(const Json& state, const std::string& origin) {
  ETHEAD_CHECK(state.contains("sampler"), "'", origin, "' lacks sampler");
  sampler_->SetState(state["sampler"]);
}

StepResult GeneratorTask::Step(int64_t) {
  const data::WindowBatch batch = sampler_->Next(cfg_.train.batch / process_->world);
  diffusion::LossTerms t = Forward(batch);
  StepResult r;
  r.loss = t.at("total");
  r.terms.assign(t.begin(), t.end());
  return r;
}

Json GeneratorTask::LogFields(const Means& means, double) const {
  Json losses = Json::object();
  for (const auto& [k, mean] : means) losses[k] = mean;
  return {{"epoch", sampler_->epoch()}, {"loss", losses}};
}

std::string GeneratorTask::Status(const Means& means, double lr) const {
  double total = 0.0;
  for (const auto& [k, mean] : means)
    if (k == "total") total = mean;
  char status[96];
  std::snprintf(status, sizeof status, "loss %.4g lr %.2g", total, lr);
  return status;
}

Json GeneratorTask::Validate(int64_t step) {
  if (val_.empty()) return Json::object();
  const auto t0 = std::chrono::steady_clock::now();
  if (!baselines_logged_) {
    for (const char* kind : {"mean", "zero"}) {
      const auto r = EvaluateBaseline(kind, train_, val_, flame_cpu_, regions_, cfg_.metrics);
      Log({{"type", "baseline"},
           {"step", step},
           {"baseline", kind},
           {"metrics", MetricsRecord(r)}});
    }
    baselines_logged_ = true;
  }
  if (!tuned_.empty()) {
    // The validation clips' features come from the backbones as tuned so far.
    at::NoGradGuard no_grad;
    for (auto& c : val_) {
      model::SpeechFeatureFrames f =
          featurizer_->Compute(c.audio.data_ptr<float>(), c.audio.numel());
      c.content = f.content;
      c.emotion_features = f.emotion;
    }
    data::NormaliseFeatures(model_->stats().To(c10::Device(c10::kCPU)), val_);
  }
  const auto report =
      EvaluateModel(*model_, val_, cfg_.train.val_sampler, static_cast<uint64_t>(cfg_.train.seed),
                    cfg_.train.val_batch, flame_cpu_, regions_, cfg_.metrics);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const Json record = {
      {"type", "val"}, {"step", step}, {"seconds", secs}, {"metrics", MetricsRecord(report)}};
  Log(record);
  io::WriteFileAtomic((run_ / "val_metrics.md").string(), report.ToMarkdown());
  const auto& m = record["metrics"];
  spdlog::info("step {}: validation LVE {} FDD {} ({:.1f} s)", step, m.value("lve", Json()).dump(),
               m.value("fdd", Json()).dump(), secs);
  return record;
}

}  // namespace

RunResult Train(const RunConfig& config, const TrainOptions& options) {
  ETHEAD_CHECK(!options.data.empty(), "train: no --data folder");
  ETHEAD_CHECK(!options.output.empty(), "train: no --output run folder");
  // Before the run folder exists: a bad --data leaves nothing behind.
  ETHEAD_CHECK(fs::is_directory(options.data), "data folder '", options.data, "' does not exist");
  GeneratorTask task(config, options);
  return RunTraining(task, options);
}

}  // namespace ethead::train
