// audio::LoadAudio on any bytes as a file (WAV, and whatever else libsndfile
// recognises in them), resampled to 16 kHz. Accepted signals must be finite
// and within [-1, 1].
#include <cmath>

#include "ethead/audio/decode.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  ethead::fuzz::Init();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace ethead;
  static const std::string path = fuzz::TempPath("input.wav");
  fuzz::WriteFile(path, data, size);
  fuzz::ExpectError(path, [&] {
    audio::AudioFileInfo info;
    const std::vector<float> s = audio::LoadAudio(path, audio::kSpeechRate, &info);
    if (s.empty()) fuzz::Finding("LoadAudio returned an empty signal");
    for (float v : s) {
      if (!(std::fabs(v) <= 1.0f)) fuzz::Finding("sample outside [-1, 1] or not finite");
    }
  });
  return 0;
}
