// The transferable part of a MASE pre-training run (paper: "only the speech
// encoder from the teacher network is retained"): the teacher's audio branch
// and fusion with its placeholder tokens, as mase::SpeechEncoder, written as
// <output>/model.safetensors + config.json (+ export.json: where it came
// from). The facade behind `ethead export-encoder`.
#ifndef ETHEAD_TRAIN_EXPORT_ENCODER_H_
#define ETHEAD_TRAIN_EXPORT_ENCODER_H_

#include <cstdint>
#include <string>

namespace ethead::train {

struct ExportedEncoder {
  std::string checkpoint;  // the checkpoint folder read
  int64_t step = 0;        // its training step
  int64_t dim = 0;         // feature width
};

// `run`: a pre-training run folder; `checkpoint`: "" (the newest), a
// checkpoint folder name under <run>/checkpoints ("step_00001000") or a step
// number ("1000"). `output` must not exist, be empty, or be an earlier
// export (it holds export.json); anything else is refused untouched. The
// folder appears complete or not at all.
ExportedEncoder ExportSpeechEncoder(const std::string& run, const std::string& checkpoint,
                                    const std::string& output);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_EXPORT_ENCODER_H_
