#include "ethead/mase/losses.h"

#include <ATen/ATen.h>
#include <c10/core/GradMode.h>

#include <algorithm>
#include <cmath>

#include "ethead/core/error.h"

namespace ethead::mase {

at::Tensor MaskedRegressionLoss(const at::Tensor& student, const at::Tensor& teacher,
                                const at::Tensor& mask) {
  ETHEAD_CHECK(student.sizes() == teacher.sizes() && student.dim() == 3 &&
                   mask.sizes() == student.sizes().slice(0, 2),
               "mase L_reg: student ", student.sizes(), ", teacher ", teacher.sizes(), ", mask ",
               mask.sizes());
  at::Tensor d = (student.to(at::kFloat) - teacher.detach().to(at::kFloat)).pow(2).sum(-1);
  at::Tensor m = mask.to(at::kFloat);
  return (d * m).sum() / m.sum().clamp_min(1.0);
}

at::Tensor TeacherProbabilities(const at::Tensor& teacher, const at::Tensor& centre,
                                double teacher_temp) {
  return at::softmax((teacher.to(at::kFloat) - centre.to(at::kFloat)) / teacher_temp, -1);
}

at::Tensor DinoLoss(const at::Tensor& student, const at::Tensor& teacher, const at::Tensor& centre,
                    double student_temp, double teacher_temp) {
  at::Tensor q = TeacherProbabilities(teacher, centre, teacher_temp).detach();
  at::Tensor log_p = at::log_softmax(student.to(at::kFloat) / student_temp, -1);
  return (-(q * log_p).sum(-1)).mean();
}

at::Tensor UpdatedCentre(const at::Tensor& centre, const at::Tensor& teacher, double momentum) {
  at::Tensor batch = teacher.detach().to(at::kFloat).mean(0);
  return centre * momentum + batch * (1.0 - momentum);
}

double TeacherTemperature(const MaseDistillationConfig& c, int64_t step) {
  if (c.teacher_temp_warmup_steps <= 0 || step >= c.teacher_temp_warmup_steps)
    return c.teacher_temp;
  const double f = double(std::max<int64_t>(step, 0)) / double(c.teacher_temp_warmup_steps);
  return c.teacher_temp_start + (c.teacher_temp - c.teacher_temp_start) * f;
}

double EmaMomentum(const MaseDistillationConfig& c, int64_t step, int64_t total_steps) {
  const double f = std::clamp(double(step) / double(std::max<int64_t>(total_steps, 1)), 0.0, 1.0);
  return c.ema_momentum_final -
         (c.ema_momentum_final - c.ema_momentum) * (std::cos(M_PI * f) + 1.0) / 2.0;
}

void EmaUpdate(const std::vector<at::Tensor>& teacher, const std::vector<at::Tensor>& student,
               double momentum) {
  ETHEAD_CHECK(teacher.size() == student.size(), "mase EMA: ", teacher.size(),
               " teacher tensors for ", student.size(), " student tensors");
  c10::NoGradGuard no_grad;
  // Multi-tensor kernels: two launches for all tensors, the arithmetic of
  // mul_ and add_ per element (no graph is recorded under the guard).
  at::_foreach_mul_(teacher, momentum);
  at::_foreach_add_(teacher, student, 1.0 - momentum);
}

}  // namespace ethead::mase
