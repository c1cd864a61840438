#include "ethead/audio/stream_resample.h"

#include <soxr.h>

#include <cmath>

#include "ethead/core/error.h"

namespace ethead::audio {

struct StreamingResampler::Impl {
  double ratio = 1;
  soxr_t soxr = nullptr;
  int64_t in_total = 0, out_total = 0;
  bool finished = false;

  // Runs soxr on n samples (in == nullptr: drains) and appends what it gives.
  void Run(const float* in, size_t n, std::vector<float>* out) {
    size_t consumed = 0;
    while (true) {
      const size_t room = static_cast<size_t>(std::ceil((n - consumed) * ratio)) + 4096;
      const size_t old = out->size();
      out->resize(old + room);
      size_t idone = 0, odone = 0;
      soxr_error_t err = soxr_process(soxr, in ? in + consumed : nullptr, n - consumed, &idone,
                                      out->data() + old, room, &odone);
      ETHEAD_CHECK(!err, "libsoxr failed: ", err);
      out->resize(old + odone);
      consumed += idone;
      if (in ? consumed >= n : odone == 0) break;
    }
  }
};

StreamingResampler::StreamingResampler(double in_rate, double out_rate)
    : impl_(std::make_unique<Impl>()) {
  for (double r : {in_rate, out_rate})
    ETHEAD_CHECK(std::isfinite(r) && r >= 1000 && r <= 768000, "sample rate ", r,
                 " Hz is outside [1000, 768000] Hz");
  impl_->ratio = out_rate / in_rate;
  soxr_error_t err = nullptr;
  soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
  soxr_quality_spec_t q = soxr_quality_spec(SOXR_HQ, 0);
  soxr_runtime_spec_t rt = soxr_runtime_spec(1);
  impl_->soxr = soxr_create(in_rate, out_rate, 1, &err, &io, &q, &rt);
  ETHEAD_CHECK(impl_->soxr && !err, "libsoxr cannot resample ", in_rate, " Hz to ", out_rate,
               " Hz: ", err ? err : "unknown error");
}

StreamingResampler::~StreamingResampler() {
  if (impl_->soxr) soxr_delete(impl_->soxr);
}

std::vector<float> StreamingResampler::Push(const float* in, int64_t n) {
  ETHEAD_CHECK(!impl_->finished, "resampler: Push after Finish");
  ETHEAD_CHECK(n >= 0, "resampler: a negative sample count ", n);
  std::vector<float> out;
  if (n == 0) return out;
  impl_->Run(in, static_cast<size_t>(n), &out);
  impl_->in_total += n;
  // Never more than the total will have (soxr's flush may end a sample early or late).
  const auto cap = static_cast<int64_t>(std::llround(impl_->in_total * impl_->ratio));
  if (impl_->out_total + static_cast<int64_t>(out.size()) > cap) out.resize(cap - impl_->out_total);
  impl_->out_total += static_cast<int64_t>(out.size());
  return out;
}

std::vector<float> StreamingResampler::Finish() {
  ETHEAD_CHECK(!impl_->finished, "resampler: Finish twice");
  impl_->finished = true;
  std::vector<float> out;
  impl_->Run(nullptr, 0, &out);
  const auto total = static_cast<int64_t>(std::llround(impl_->in_total * impl_->ratio));
  out.resize(static_cast<size_t>(std::max<int64_t>(0, total - impl_->out_total)), 0.0f);
  impl_->out_total = total;
  return out;
}

}  // namespace ethead::audio
