// Frame-rate alignment between the speech backbones (50 Hz) and the motion
// rate (25 fps, docs/design.md). The number of motion frames of a clip is
// round(duration * fps) with duration = samples / sample_rate (halves round
// away from zero), whatever the backbone produced; features are resampled to
// exactly that many frames by linear interpolation with align_corners, so the
// first and last feature frames land on the first and last motion frames.
#ifndef ETHEAD_BACKBONES_ALIGN_H_
#define ETHEAD_BACKBONES_ALIGN_H_

#include <ATen/core/Tensor.h>

#include <cstdint>

#include "ethead/core/rates.h"

namespace ethead::backbones {

// round(samples / sample_rate * fps); throws for non-positive rates.
int64_t MotionFrames(int64_t samples, double sample_rate = kSpeechRate, double fps = kMotionFps);

// features (B, T, C) -> (B, frames, C), linear with align_corners. T == 1
// repeats the frame; frames must be >= 1. Differentiable, no host sync.
at::Tensor ResampleFrames(const at::Tensor& features, int64_t frames);

// Both steps for a clip of `samples` audio samples: (B, T, C) -> (B, MotionFrames, C).
at::Tensor AlignToMotion(const at::Tensor& features, int64_t samples,
                         double sample_rate = kSpeechRate, double fps = kMotionFps);

}  // namespace ethead::backbones

#endif  // ETHEAD_BACKBONES_ALIGN_H_
