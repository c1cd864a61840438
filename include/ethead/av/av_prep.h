// `ethead prep av`: a folder of talking-head videos (+ sidecar .wav) into the
// audio-visual cache of av/av_cache.h (docs/mase-data.md). Per clip: the
// face crops at 25 fps (video/face_video.h), the sound (video/clip_audio.h),
// log-Mel and F0 from the audio front end (audio/features.h) and the emotion
// saliency |z(log F0)| against the speaker's long-term log-F0 statistics when
// the layout names speakers, else against the clip's own (audio/saliency.h).
//
// The cache is written shard by shard, each atomically (the .npz, then a
// small shards/shard_NNNNN.json that records what the shard holds and the
// settings and baselines it was made with); a rerun with the same --output
// reuses every shard whose record still matches and writes index.json last.
// Built only with the video reader (OpenCV).
#ifndef ETHEAD_AV_AV_PREP_H_
#define ETHEAD_AV_AV_PREP_H_

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/audio/features.h"
#include "ethead/video/face_video.h"

namespace ethead::av {

struct AvPrepConfig {
  video::FaceCropConfig video;  // face_size, crop, detector settings (fps must be 25)
  audio::FeatureConfig front_end;
  int64_t shard_clips = 64;       // clips per shard
  std::string speakers = "auto";  // "auto": per-speaker baselines when the layout names
                                  // every clip's speaker; "none": per clip
  bool compress = false;          // deflate shard members (smaller, slower to read)

  template <typename V>
  void Fields(V& v) {
    v("video", video);
    v("front_end", front_end);
    v("shard_clips", shard_clips);
    v("speakers", speakers);
    v("compress", compress);
  }
  void Validate() const;
};

// What the layout says about a clip, from its path below the input folder:
// a RAVDESS name (03-01-EE-II-SS-RR-AA) gives speaker "Actor_AA" and emotion
// EE; otherwise a clip inside a folder has that folder (its path below the
// input) as speaker; a clip directly in the input folder has none ("").
struct AvClipLabel {
  std::string speaker;
  int64_t emotion = 0;  // 1..8, 0 unknown
};
AvClipLabel LabelAvClip(const std::string& relative_path);

struct AvPrepSummary {
  int64_t clips = 0;    // in the cache
  int64_t skipped = 0;  // reported and left out
  int64_t shards_written = 0, shards_reused = 0;
  std::string baseline;  // "speaker" | "clip"
  double elapsed_seconds = 0;
};

// Every video below `input` (recursively, by extension, sorted) into the
// cache `output`. `output` may be missing, empty, or an earlier cache of the
// same settings (resumed); anything else is refused, and nothing this
// function did not write is ever removed. Clips that cannot be read (no
// frames, no audio, no face, too short) are logged, listed in the index's
// "skipped" and left out; no clip at all is an error.
AvPrepSummary WriteAvCache(const std::string& input, const std::string& output,
                           const AvPrepConfig& config, int64_t threads = 1);

}  // namespace ethead::av

#endif  // ETHEAD_AV_AV_PREP_H_
