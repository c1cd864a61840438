#include "ethead/train/latent_train.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/random.h"
#include "ethead/core/rates.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/flame/rotations.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/checkpoint.h"
#include "ethead/model/speech_features.h"
#include "ethead/train/loop.h"

namespace ethead::train {
namespace fs = std::filesystem;

OptimizerConfig LatentLoopConfig::DefaultOptimizer() {
  OptimizerConfig o;
  o.lr = 1e-4;
  o.weight_decay = 0.01;
  o.warmup_steps = 1000;
  o.schedule = "cosine";
  o.grad_clip = 1.0;
  return o;
}

void LatentLoopConfig::Validate() const {
  LoopConfig::Validate(2, " (the other windows are the negatives)");
  ETHEAD_CHECK(val_every >= 1, "val_every: must be >= 1, got ", val_every);
  ETHEAD_CHECK(val_candidates >= 2 && val_candidates <= kMaxBatch,
               "val_candidates: must be in [2, ", kMaxBatch, "], got ", val_candidates);
}

namespace {

// Cuts or repeats the last frame to `frames` rows.
at::Tensor FitFrames(const at::Tensor& x, int64_t frames) {
  if (x.size(0) >= frames) return x.narrow(0, 0, frames);
  return at::cat({x, x.narrow(0, x.size(0) - 1, 1).expand({frames - x.size(0), x.size(1)})}, 0);
}

}  // namespace

std::vector<LatentClip> LoadLatentClips(const std::string& root, const mase::SpeechEncoder& encoder,
                                        int64_t jaw_dims) {
  const std::vector<data::ClipFiles> files = data::ListClips(root);
  std::vector<LatentClip> clips(files.size());
  Progress progress("speech features of " + root, static_cast<int64_t>(files.size()), "clips");
  for (size_t i = 0; i < files.size(); ++i) {
    const data::ClipFiles& f = files[i];
    LatentClip& c = clips[i];
    WithContext("clip '" + f.motion + "'", [&] {
      c.name = f.name;
      const flame::FlameSequence seq = flame::ReadFlameSequence(f.motion);
      ETHEAD_CHECK(std::abs(seq.fps - kMotionFps) < 1e-6, "motion at ", seq.fps, " fps, the ",
                   "latent space works at ", kMotionFps);
      const std::vector<float> signal = model::LoadUtterance(f.audio);
      const at::Tensor speech = encoder.Encode(signal);
      const int64_t frames = speech.size(0);
      ETHEAD_CHECK(std::abs(seq.frames() - frames) <= 1, "the motion has ", seq.frames(),
                   " frames but its audio '", f.audio, "' has ", frames, " at ", kMotionFps,
                   " fps");
      const at::Tensor exp = FitFrames(seq.exp.to(at::kFloat), frames);
      const at::Tensor jaw = FitFrames(seq.jaw.to(at::kFloat), frames);
      const at::Tensor neck = FitFrames(seq.neck.to(at::kFloat), frames);
      c.face = at::cat({exp, jaw.narrow(1, 0, jaw_dims)}, 1).contiguous();
      c.head = flame::MatrixToSixD(flame::AxisAngleToMatrix(neck)).contiguous();
      c.speech = speech.to(at::kFloat).contiguous();
    });
    progress.Advance();
  }
  progress.Finish();
  return clips;
}

Json EvaluateRetrieval(const latent::LatentSpace& space, const std::vector<LatentClip>& clips,
                       int64_t candidates) {
  const int64_t w = space.window();
  std::vector<at::Tensor> sp, face, head;
  for (const LatentClip& c : clips)
    for (int64_t s = 0; s + w <= c.face.size(0); s += w) {
      sp.push_back(c.speech.narrow(0, s, w));
      face.push_back(c.face.narrow(0, s, w));
      head.push_back(c.head.narrow(0, s, w));
    }
  const int64_t n = static_cast<int64_t>(sp.size());
  ETHEAD_CHECK(n >= candidates, "retrieval: ", n, " windows of ", w, " frames; a group needs ",
               candidates);
  // Each window takes part in one group per round; rounds differ in the partition.
  constexpr int kRounds = 8;
  const int64_t groups = n / candidates;
  c10::NoGradGuard no_grad;
  const at::Tensor e_sp = space.Speech(at::stack(sp));
  const at::Tensor e_m[2] = {space.Face(at::stack(face)), space.Head(at::stack(head))};
  double sums[2][4] = {{0, 0, 0, 0}, {0, 0, 0, 0}};
  std::vector<int64_t> order(static_cast<size_t>(n));
  for (int round = 0; round < kRounds; ++round) {
    for (int64_t i = 0; i < n; ++i) order[static_cast<size_t>(i)] = i;
    std::mt19937_64 rng(12345 + static_cast<uint64_t>(round));
    std::shuffle(order.begin(), order.end(), rng);
    for (int64_t g = 0; g < groups; ++g) {
      const at::Tensor idx = at::tensor(std::vector<int64_t>(order.begin() + g * candidates,
                                                             order.begin() + (g + 1) * candidates),
                                        at::kLong)
                                 .to(e_sp.device());
      const at::Tensor a = e_sp.index_select(0, idx);
      for (int m = 0; m < 2; ++m) {
        const at::Tensor b = e_m[m].index_select(0, idx);
        const at::Tensor sim = a.matmul(b.t());
        const at::Tensor diag = sim.diagonal();
        sums[m][0] += latent::RetrievalTopK(a, b, 1).item<double>();
        sums[m][1] += latent::RetrievalTopK(a, b, 5).item<double>();
        sums[m][2] += diag.mean().item<double>();
        sums[m][3] +=
            ((sim.sum() - diag.sum()) / double(candidates * (candidates - 1))).item<double>();
      }
    }
  }
  const double total = double(groups) * kRounds;
  Json out = {{"windows", n},
              {"groups", groups},
              {"rounds", kRounds},
              {"candidates", candidates},
              {"chance_top1", 1.0 / double(candidates)},
              {"chance_top5", std::min(5.0, double(candidates)) / double(candidates)}};
  const char* names[2] = {"face", "head"};
  for (int m = 0; m < 2; ++m)
    out[names[m]] = {{"top1", sums[m][0] / total},
                     {"top5", sums[m][1] / total},
                     {"cos_pos", sums[m][2] / total},
                     {"cos_neg", sums[m][3] / total}};
  return out;
}

namespace {

class LatentTask : public TrainingTask {
 public:
  LatentTask(LatentTrainConfig config, LatentTrainOptions options)
      : cfg_(std::move(config)), opt_(std::move(options)) {}

  const char* name() const override { return "train-latent"; }
  const LoopConfig& loop() const override { return cfg_.train; }
  std::string InputsDescription() const override { return "data '" + opt_.data + "'"; }
  std::vector<std::pair<std::string, std::string>> Inputs() const override {
    return {{"data", opt_.data}, {"val", opt_.val}, {"encoder", opt_.encoder}};
  }
  // The encoder and the data are checked before the run folder is touched.
  void LoadInputs(const Process& process) override;
  void Build(const Process& process, const std::string& resume_from, const Json& saved) override;
  std::vector<std::pair<std::string, at::Tensor>> Parameters() override { return params_; }
  Json RunConfigJson() const override { return ToJson(cfg_); }
  Json CheckpointConfigJson() const override;
  StepResult Step(int64_t step) override;
  io::TensorMap State() const override { return space_->State(); }
  void LoadState(const io::TensorMap& state, const std::string& source) override {
    space_->LoadState(state, source);
  }
  Json LogFields(const Means& m, double steps_per_s) const override;
  std::string Status(const Means& m, double lr) const override;
  int64_t validate_every() const override { return val_.empty() ? 0 : cfg_.train.val_every; }
  Json Validate(int64_t step) override;

 private:
  // The batch of step `step`: (B, W) global frame indices into the stacked clips.
  at::Tensor Draw(int64_t step) const;
  // This process's rows (B / world, D) of a batch embedding, among the other
  // processes' rows (B, D): the gradient flows through this process's own.
  at::Tensor WholeBatch(const at::Tensor& local) const;

  LatentTrainConfig cfg_;
  LatentTrainOptions opt_;
  const Process* process_ = nullptr;
  c10::Device device_{c10::kCPU};
  std::unique_ptr<mase::SpeechEncoder> encoder_;
  std::string fingerprint_;
  std::vector<LatentClip> clips_, val_;
  at::Tensor face_cpu_, head_cpu_;
  at::Tensor face_all_, head_all_, speech_all_;  // every clip's frames stacked, on the device
  std::vector<int64_t> starts_;                  // the first frame of each window position
  std::unique_ptr<latent::LatentSpace> space_;
  std::vector<std::pair<std::string, at::Tensor>> params_;
};

void LatentTask::LoadInputs(const Process& process) {
  device_ = process.device;
  cfg_.model.Validate();
  cfg_.train.Validate();
  // E_sp embeds every clip once, on the training device (its output comes back to the CPU).
  encoder_ =
      std::make_unique<mase::SpeechEncoder>(mase::SpeechEncoder::Load(opt_.encoder, device_));
  fingerprint_ = mase::EncoderFingerprint(opt_.encoder);
  const std::string enc_config = (fs::path(opt_.encoder) / "config.json").string();
  if (cfg_.model.speech_dim)
    ETHEAD_CHECK(*cfg_.model.speech_dim == encoder_->dim(), "model.speech_dim is ",
                 *cfg_.model.speech_dim, " but the speech encoder '", enc_config, "' has width ",
                 encoder_->dim(),
                 ": the latent space lives in the encoder's space (set model.speech_dim=null)");
  cfg_.model.speech_dim = encoder_->dim();
  if (opt_.resume) {
    // The encoder must be the run's: checked before the clips are embedded.
    const std::string file =
        (fs::path(io::ResolveCheckpoint(opt_.output)) / "config.json").string();
    const Json j = LoadJsonFile(file);
    ETHEAD_CHECK(j.contains("encoder") && j["encoder"].contains("fingerprint"), "'", file,
                 "': no encoder.fingerprint");
    const std::string fp = j["encoder"]["fingerprint"].get<std::string>();
    ETHEAD_CHECK(fp == fingerprint_, "--resume: the run '", opt_.output,
                 "' was trained against the speech encoder ", fp, " (", file, "), but '",
                 (fs::path(opt_.encoder) / "model.safetensors").string(), "' is ", fingerprint_,
                 ": resume with the run's encoder (", j["encoder"].value("dir", std::string("?")),
                 ")");
  }
  clips_ = LoadLatentClips(opt_.data, *encoder_, cfg_.model.jaw_dims);
  const int64_t w = cfg_.model.window;
  if (!opt_.val.empty()) {
    val_ = LoadLatentClips(opt_.val, *encoder_, cfg_.model.jaw_dims);
    int64_t windows = 0;
    for (const LatentClip& c : val_) windows += c.face.size(0) / w;
    ETHEAD_CHECK(windows >= cfg_.train.val_candidates, "--val folder '", opt_.val, "' holds ",
                 windows, " windows of ", w, " frames; train.val_candidates needs ",
                 cfg_.train.val_candidates);
  }
  int64_t offset = 0, skipped = 0;
  std::vector<at::Tensor> f, h, s;
  for (const LatentClip& c : clips_) {
    const int64_t t = c.face.size(0);
    if (t < w) {
      ++skipped;
    } else {
      for (int64_t i = 0; i + w <= t; ++i) starts_.push_back(offset + i);
    }
    f.push_back(c.face);
    h.push_back(c.head);
    s.push_back(c.speech);
    offset += t;
  }
  ETHEAD_CHECK(!starts_.empty(), "data folder '", opt_.data, "': no clip has ", w,
               " frames (model.window)");
  if (skipped > 0)
    spdlog::warn("{} clips of '{}' are shorter than a window of {} frames", skipped, opt_.data, w);
  face_cpu_ = at::cat(f, 0);
  head_cpu_ = at::cat(h, 0);
  face_all_ = face_cpu_.to(device_);
  head_all_ = head_cpu_.to(device_);
  speech_all_ = at::cat(s, 0).to(device_);
}

void LatentTask::Build(const Process& process, const std::string& resume_from, const Json& saved) {
  process_ = &process;
  if (!resume_from.empty()) {
    // The model is the run's; the loop settings may change (e.g. more steps).
    const std::string file = (fs::path(resume_from) / "config.json").string();
    Json j = saved;
    j.erase("encoder");
    const LatentTrainConfig old = WithContext("checkpoint '" + resume_from + "' config.json",
                                              [&] { return FromJson<LatentTrainConfig>(j); });
    ETHEAD_CHECK(ToJson(cfg_.model) == ToJson(old.model),
                 "--resume: the config's model differs from the run's (", file,
                 "); resume with the run's own config: ethead train-latent --resume --config ",
                 (fs::path(opt_.output) / "config.json").string());
  }
  SeedEverything(static_cast<uint64_t>(cfg_.train.seed));  // initial weights from the run's seed
  space_ = std::make_unique<latent::LatentSpace>(cfg_.model, fingerprint_, device_);
  // The input statistics of the training frames (a fresh run; a resumed one loads them).
  auto stats = [&](const at::Tensor& x, latent::MotionEncoder& e) {
    const at::Tensor xd = x.to(at::kDouble);
    const at::Tensor sd = xd.std(0, /*unbiased=*/false);
    const double floor = std::max(sd.max().item<double>() * cfg_.model.std_floor, 1e-8);
    e->SetStats(xd.mean(0).to(at::kFloat), sd.clamp_min(floor).to(at::kFloat));
  };
  stats(face_cpu_, space_->face_encoder());
  stats(head_cpu_, space_->head_encoder());
  {
    const at::Tensor xd = speech_all_.cpu().to(at::kDouble);
    const at::Tensor sd = xd.std(0, /*unbiased=*/false);
    const double floor = std::max(sd.max().item<double>() * cfg_.model.std_floor, 1e-8);
    space_->SetSpeechStats(xd.mean(0).to(at::kFloat), sd.clamp_min(floor).to(at::kFloat));
  }
  for (auto [prefix, e] :
       {std::pair<std::string, latent::MotionEncoder*>{"face.", &space_->face_encoder()},
        std::pair<std::string, latent::MotionEncoder*>{"head.", &space_->head_encoder()}}) {
    (*e)->train();
    for (auto& p : (*e)->named_parameters()) {
      p.value().set_requires_grad(true);
      params_.emplace_back(prefix + p.key(), p.value());
    }
  }
  spdlog::info("train-latent on {} clips of '{}' ({} windows; {} steps of {}, {})", clips_.size(),
               opt_.data, starts_.size(), cfg_.train.steps, cfg_.train.batch, device_.str());
}

Json LatentTask::CheckpointConfigJson() const {
  Json j = ToJson(cfg_);
  j["encoder"] = {{"fingerprint", fingerprint_},
                  {"dir", fs::absolute(opt_.encoder).lexically_normal().string()}};
  return j;
}

at::Tensor LatentTask::Draw(int64_t step) const {
  std::mt19937_64 rng(static_cast<uint64_t>(cfg_.train.seed) * 0x9E3779B97F4A7C15ull +
                      static_cast<uint64_t>(step));
  std::uniform_int_distribution<size_t> pick(0, starts_.size() - 1);
  const int64_t b = cfg_.train.batch, w = cfg_.model.window;
  std::vector<int64_t> first(static_cast<size_t>(b));
  for (auto& s : first) s = starts_[pick(rng)];
  const at::Tensor f = at::tensor(first, at::kLong).unsqueeze(1);
  return (f + at::arange(w, at::kLong).unsqueeze(0)).to(device_);
}

at::Tensor LatentTask::WholeBatch(const at::Tensor& local) const {
  if (process_->world == 1) return local;
  const int64_t n = local.size(0), r = process_->rank;
  const at::Tensor all = process_->Gather(local);
  return at::cat(
      {all.narrow(0, 0, r * n), local, all.narrow(0, (r + 1) * n, all.size(0) - (r + 1) * n)});
}

// InfoNCE's negatives are the whole global batch: each process encodes its
// contiguous rows, the embeddings are gathered, and every process computes
// the same loss. Its gradient reaches only the process's own rows, so the
// backward runs on world x the loss: the all-reduced mean of the processes'
// gradients is then the gradient of the loss of one process on the whole batch.
StepResult LatentTask::Step(int64_t step) {
  const double tau = cfg_.model.temperature;
  const int64_t world = process_->world;
  at::Tensor idx = Draw(step);  // (B, W), the global batch
  const int64_t local = idx.size(0) / world;
  idx = idx.narrow(0, process_->rank * local, local);
  const at::Tensor flat = idx.reshape({-1});
  const int64_t b = idx.size(0), w = idx.size(1);
  const at::Tensor face = face_all_.index_select(0, flat).view({b, w, -1});
  const at::Tensor head = head_all_.index_select(0, flat).view({b, w, -1});
  const at::Tensor sp =
      WholeBatch(space_->Speech(speech_all_.index_select(0, flat).view({b, w, -1})));
  const at::Tensor fm = WholeBatch(space_->face_encoder()->forward(face));
  const at::Tensor hm = WholeBatch(space_->head_encoder()->forward(head));
  const at::Tensor l_face = latent::InfoNce(sp, fm, tau);
  const at::Tensor l_head = latent::InfoNce(sp, hm, tau);
  const at::Tensor loss = l_face + l_head;
  StepResult r;
  r.loss = world == 1 ? loss : loss * double(world);
  at::NoGradGuard no_grad;
  r.terms = {{"total", loss.detach()},
             {"face", l_face.detach()},
             {"head", l_head.detach()},
             {"top1_face", latent::RetrievalTopK(sp.detach(), fm.detach(), 1)},
             {"top1_head", latent::RetrievalTopK(sp.detach(), hm.detach(), 1)}};
  return r;
}

Json LatentTask::LogFields(const Means& m, double steps_per_s) const {
  const int64_t batch = cfg_.train.batch;
  return {{"loss", {{"total", m[0].second}, {"face", m[1].second}, {"head", m[2].second}}},
          {"top1", {{"face", m[3].second}, {"head", m[4].second}, {"chance", 1.0 / double(batch)}}},
          {"windows_per_s", steps_per_s * batch}};
}

std::string LatentTask::Status(const Means& m, double) const {
  char status[128];
  std::snprintf(status, sizeof status, "loss %.4g top1 face %.2f head %.2f", m[0].second,
                m[3].second, m[4].second);
  return status;
}

Json LatentTask::Validate(int64_t step) {
  space_->face_encoder()->eval();
  space_->head_encoder()->eval();
  Json r = EvaluateRetrieval(*space_, val_, cfg_.train.val_candidates);
  space_->face_encoder()->train();
  space_->head_encoder()->train();
  r["type"] = "val";
  r["step"] = step;
  Log(r);
  return r;
}

}  // namespace

RunResult TrainLatent(const LatentTrainConfig& config, const LatentTrainOptions& options) {
  ETHEAD_CHECK(!options.encoder.empty(), "train-latent: no --encoder (an export-encoder folder)");
  ETHEAD_CHECK(!options.data.empty(), "train-latent: no --data clip folder");
  ETHEAD_CHECK(!options.output.empty(), "train-latent: no --output run folder");
  ETHEAD_CHECK(fs::is_directory(options.encoder), "speech encoder folder '", options.encoder,
               "' does not exist");
  ETHEAD_CHECK(fs::is_directory(options.data), "data folder '", options.data, "' does not exist");
  if (!options.val.empty())
    ETHEAD_CHECK(fs::is_directory(options.val), "--val folder '", options.val, "' does not exist");
  LatentTask task(config, options);
  return RunTraining(task, options);
}

}  // namespace ethead::train
