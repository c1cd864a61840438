// MASE's losses (Algorithm 1): L_reg, the mean over masked positions of the
// squared distance between the student's and the teacher's fused tokens
// (iBOT-style masked-token distillation with the paper's MSE), and L_cls,
// DINO's cross-entropy between the centred, sharpened teacher distribution and
// the student's; DINO's centre EMA, temperature warm-up and cosine EMA
// momentum; the teacher EMA update itself.
#ifndef ETHEAD_MASE_LOSSES_H_
#define ETHEAD_MASE_LOSSES_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <vector>

#include "ethead/mase/config.h"

namespace ethead::mase {

// (1/M) sum over masked (b, n) of ||student (b, n) - teacher (b, n)||^2:
// student and teacher (B, N, D) (the teacher is detached here), mask (B, N)
// bool with M = mask.sum() > 0 -> scalar.
at::Tensor MaskedRegressionLoss(const at::Tensor& student, const at::Tensor& teacher,
                                const at::Tensor& mask);

// softmax((teacher - centre) / teacher_temp): teacher (B, K), centre (K,) -> (B, K).
at::Tensor TeacherProbabilities(const at::Tensor& teacher, const at::Tensor& centre,
                                double teacher_temp);

// DINO's L_cls: mean over the batch of -sum_k q_k log softmax(student / student_temp)_k,
// q = TeacherProbabilities (detached); student (B, K) -> scalar.
at::Tensor DinoLoss(const at::Tensor& student, const at::Tensor& teacher, const at::Tensor& centre,
                    double student_temp, double teacher_temp);

// DINO's centre update: centre m + mean over the batch of teacher (B, K) (1 - m).
at::Tensor UpdatedCentre(const at::Tensor& centre, const at::Tensor& teacher, double momentum);

// DINO's teacher temperature: linear from teacher_temp_start to teacher_temp
// over teacher_temp_warmup_steps, then constant.
double TeacherTemperature(const MaseDistillationConfig& config, int64_t step);

// DINO's cosine momentum schedule: final - (final - base) (cos(pi step / total) + 1) / 2
// (base at step 0, final at total; constant when they are equal).
double EmaMomentum(const MaseDistillationConfig& config, int64_t step, int64_t total_steps);

// teacher <- m teacher + (1 - m) student, element-wise, in place (no grad).
void EmaUpdate(const std::vector<at::Tensor>& teacher, const std::vector<at::Tensor>& student,
               double momentum);

}  // namespace ethead::mase

#endif  // ETHEAD_MASE_LOSSES_H_
