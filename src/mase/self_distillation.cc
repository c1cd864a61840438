#include "ethead/mase/self_distillation.h"

#include <ATen/ATen.h>
#include <ATen/record_function.h>
#include <c10/core/GradMode.h>

#include "ethead/core/error.h"
#include "ethead/io/state_dict.h"
#include "ethead/mase/losses.h"

namespace ethead::mase {

SelfDistillationImpl::SelfDistillationImpl(MaseConfig c) : config_(std::move(c)) { reset(); }

void SelfDistillationImpl::reset() {
  config_.Validate();
  student = register_module("student", MaseNetwork(config_));
  teacher = register_module("teacher", MaseNetwork(config_));
  prosody_encoder = register_module("prosody_encoder", ProsodyEncoder(config_));
  centre = register_buffer("centre", at::zeros({config_.head.out_dim}));
  // DINO starts the teacher as a copy of the student and never trains it.
  c10::NoGradGuard no_grad;
  auto s = student->named_parameters(), t = teacher->named_parameters();
  for (const auto& p : s) t[p.key()].copy_(p.value());
  for (auto& p : teacher->parameters()) p.set_requires_grad(false);
}

at::Tensor SelfDistillationImpl::DrawDropout(int64_t batch, const at::TensorOptions& o,
                                             const BatchShard& shard) const {
  const double beta = config_.distillation.modality_dropout;
  if (beta <= 0 || !config_.visual_branch) return {};
  return shard.Rand({batch}, o.dtype(at::kFloat)) < beta;
}

MaseStepOutput SelfDistillationImpl::Forward(const MaseBatch& batch, int64_t step,
                                             int64_t total_steps) {
  const MaseConfig& c = config_;
  const auto& d = c.distillation;
  ETHEAD_CHECK(batch.mel.defined() && batch.mel.dim() == 3, "mase: batch.mel must be (B, ",
               c.MelFrames(), ", ", c.audio.mel.n_mels, ")");
  const int64_t b = batch.mel.size(0);
  ETHEAD_CHECK(batch.saliency.defined() && batch.saliency.dim() == 2 &&
                   batch.saliency.size(0) == b && batch.saliency.size(1) == c.MelFrames(),
               "mase: batch.saliency must be (", b, ", ", c.MelFrames(), "), got ",
               batch.saliency.defined() ? batch.saliency.sizes() : at::IntArrayRef{});
  const auto opts = batch.mel.options();

  // The phases are profiler scopes (bench/mase_bench --profile); free otherwise.
  // The teacher sees everything (its own modality dropout aside).
  MaseNetworkOutput t;
  {
    RECORD_USER_SCOPE("mase.teacher");
    c10::NoGradGuard no_grad;
    t = teacher->forward(batch.mel, batch.frames, at::Tensor(), at::Tensor(),
                         DrawDropout(b, opts, batch.shard));
  }

  MaseStepOutput out;
  at::Tensor audio_mask, keep;
  out.prosody = at::zeros({}, opts.dtype(at::kFloat));
  out.visual_ratio = at::zeros({}, opts.dtype(at::kFloat));
  {
    RECORD_USER_SCOPE("mase.masking");
    audio_mask = AudioMask(c, batch.saliency, batch.shard);  // (B, N_a)
    if (c.visual_branch) {
      const int64_t nv = c.VisualTokens(), k = VisualMaskCount(c, step, total_steps);
      at::Tensor visual_mask;
      if (c.masking.visual_masking == "emotion") {
        at::Tensor prosody = prosody_encoder(batch.saliency);  // (B, T_v, D)
        at::Tensor target = t.visual.detach();
        out.prosody = ProsodyInfoNce(prosody, target, c.masking.prosody_temperature);
        visual_mask = RankedMask(ProsodyScores(target, prosody.detach()), k,
                                 c.masking.candidate_factor, batch.shard);
      } else {
        visual_mask = RandomMask(b, nv, k, opts, batch.shard);
      }
      keep = VisibleIndices(visual_mask, k);
      out.visual_ratio = at::scalar_tensor(double(k) / double(nv), opts.dtype(at::kFloat));
    }
  }
  at::Tensor dropped = DrawDropout(b, opts, batch.shard);
  MaseNetworkOutput s;
  {
    RECORD_USER_SCOPE("mase.student");
    s = student->forward(batch.mel, batch.frames, audio_mask, keep, dropped);
  }

  RECORD_USER_SCOPE("mase.losses");
  const int64_t na = c.AudioTokens();
  out.reg = MaskedRegressionLoss(s.z.narrow(1, 1, na), t.z.narrow(1, 1, na), audio_mask);
  const double tau_t = TeacherTemperature(d, step);
  out.cls = DinoLoss(s.logits, t.logits, centre, d.student_temp, tau_t);
  out.loss = d.reg_weight * out.reg + d.cls_weight * out.cls + d.prosody_weight * out.prosody;

  c10::NoGradGuard no_grad;
  at::Tensor q = TeacherProbabilities(t.logits, centre, tau_t);
  out.teacher_entropy = (-(q * at::log(q.clamp_min(1e-30))).sum(-1)).mean();
  out.centre_norm = centre.norm();
  at::Tensor hit = at::zeros({c.head.out_dim}, opts.dtype(at::kFloat));
  out.prototypes_used = hit.scatter_(0, q.argmax(-1), 1.0).sum();
  out.audio_masked_fraction = audio_mask.to(at::kFloat).mean();
  out.student_dropped =
      dropped.defined() ? dropped.to(at::kFloat).mean() : at::zeros({}, opts.dtype(at::kFloat));
  if (is_training()) batch_centre = t.logits.detach().to(at::kFloat).mean(0);
  return out;
}

void SelfDistillationImpl::UpdateTeacher(int64_t step, int64_t total_steps) {
  c10::NoGradGuard no_grad;
  const double m = EmaMomentum(config_.distillation, step, total_steps);
  std::vector<at::Tensor> ts, ss;
  auto sp = student->named_parameters();
  for (const auto& p : teacher->named_parameters()) {
    ts.push_back(p.value());
    ss.push_back(sp[p.key()]);
  }
  EmaUpdate(ts, ss, m);
  if (batch_centre.defined()) {
    const double cm = config_.distillation.centre_momentum;
    centre.mul_(cm).add_(batch_centre, 1.0 - cm);
    batch_centre = at::Tensor();
  }
}

std::vector<at::Tensor> SelfDistillationImpl::StudentParameters() {
  std::vector<at::Tensor> out;
  for (const auto& p : student->parameters())
    if (p.requires_grad()) out.push_back(p);
  for (const auto& p : prosody_encoder->parameters()) out.push_back(p);
  return out;
}

io::TensorMap SelfDistillationImpl::State() const { return io::StateOf(io::ModuleTensors(*this)); }

void SelfDistillationImpl::LoadState(const io::TensorMap& state, const std::string& source) {
  io::LoadState(io::ModuleTensors(*this), state, source);
}

}  // namespace ethead::mase
