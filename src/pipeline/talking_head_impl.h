// What a TalkingHead holds, shared with its streams (streaming.cc).
#ifndef ETHEAD_SRC_PIPELINE_TALKING_HEAD_IMPL_H_
#define ETHEAD_SRC_PIPELINE_TALKING_HEAD_IMPL_H_

#include <memory>
#include <mutex>
#include <string>

#include "ethead/model/speech_features.h"
#include "ethead/pipeline/talking_head.h"

namespace ethead::pipeline {

struct TalkingHead::Impl {
  InferenceOptions options;
  std::string checkpoint;
  c10::Device device{c10::kCPU};
  std::unique_ptr<model::TalkingHeadModel> model;
  std::unique_ptr<model::SpeechFeaturizer> featurizer;
  model::MotionStats stats_cpu;
  // FLAME, loaded on first use (meshes, previews) or at once with options.vertices.
  std::once_flag flame_once;
  flame::FlameModel flame_cpu, flame_dev;
  // One generation at a time on the model: GenerateBatch and every stream's Pull.
  std::mutex mu;

  const flame::FlameModel& Flame();
  // The sampling options of utterance `index` of a call (seed + index).
  diffusion::SampleOptions SampleOptions(uint64_t seed) const;
};

}  // namespace ethead::pipeline

#endif  // ETHEAD_SRC_PIPELINE_TALKING_HEAD_IMPL_H_
