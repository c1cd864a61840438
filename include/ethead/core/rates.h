// The two rates every component agrees on (docs/design.md, "Numbers every
// part shares"): speech enters the front end, the backbones and the models
// at 16 kHz mono, and motion comes out at 25 frames per second. Configs that
// carry a rate (mel.sample_rate, features.fps) default to these.
#ifndef ETHEAD_CORE_RATES_H_
#define ETHEAD_CORE_RATES_H_

namespace ethead {

inline constexpr int kSpeechRate = 16000;  // Hz
inline constexpr double kMotionFps = 25.0;

}  // namespace ethead

#endif  // ETHEAD_CORE_RATES_H_
