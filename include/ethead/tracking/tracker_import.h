// Face-tracker fits of videos (SMIRK, EMOCA/DECA, or FLAME sequences at any
// frame rate) into the training clip format (docs/design.md: <clip>.npz with
// exp, jaw, neck, shape at 25 fps, next to <clip>.wav at 16 kHz mono), the
// way the paper builds its pseudo ground truth "after filtering and
// smoothing". docs/real-data.md describes the formats and every step:
//
//   read (names and shapes checked) -> lost frames (tracker flag, NaN/Inf) and
//   implausible jumps (rotation speed) marked -> global rotation becomes the
//   neck (root identity; optionally relative to the clip's median pose) ->
//   shape = per-clip median of the first 100 coefficients, eyelids dropped ->
//   short gaps interpolated, long ones split the clip or drop it -> resampled
//   to 25 fps (slerp for rotations, linear for coefficients) with
//   round(audio duration x 25) frames -> Savitzky-Golay smoothing.
#ifndef ETHEAD_TRACKING_TRACKER_IMPORT_H_
#define ETHEAD_TRACKING_TRACKER_IMPORT_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <string>
#include <vector>

#include "ethead/flame/sequence.h"

namespace ethead::tracking {

// smirk: pose_params (N,3) global rotation, cam (N,3), shape_params (N,300),
//        expression_params (N,50), jaw_params (N,3), eyelid_params (N,2);
// emoca: pose (N,6) global then jaw, exp (N,50), shape (N,100), cam (N,3);
// both:  fps (scalar) unless a video frame rate is given, optional valid (N,);
// flame: the project's sequence format (exp, jaw, neck, shape, fps).
enum class TrackerFormat { kSmirk, kEmoca, kFlame };
// "smirk" / "emoca" / "flame"; throws naming the bad value.
TrackerFormat ParseTrackerFormat(const std::string& name);
const char* TrackerFormatName(TrackerFormat format);

// One tracker file's frames at the source frame rate, float64.
struct TrackedFrames {
  at::Tensor rotation;  // (N, 3) axis-angle: the global head rotation (flame: the neck)
  at::Tensor jaw;       // (N, 3) axis-angle
  at::Tensor exp;       // (N, 50)
  at::Tensor shape;     // (N, S), S >= 100 (flame: the clip's shape on every row)
  at::Tensor valid;     // (N,) bool: the tracker's own flag (all true when absent)
  double fps = 0;
  bool rotation_is_neck = false;  // flame: already the neck, never made relative
  int64_t frames() const { return exp.defined() ? exp.size(0) : 0; }
};

// Reads and checks one tracker file. Every array the format names must be
// present with its shape and a floating dtype (valid: bool or 0/1 integers),
// no other array may be present, the row counts must agree. `video_fps` > 0
// overrides the file's fps (which is then optional); without either, an
// error. Errors name the file and the array.
TrackedFrames ReadTrackerFile(const std::string& path, TrackerFormat format, double video_fps = 0);

// The conversion's settings. Defaults and where they come from: docs/real-data.md.
struct ImportConfig {
  // Neck = R_median^T R_t instead of R_t (the median of the valid frames'
  // axis-angle components): the head's rest pose becomes the identity.
  bool neck_relative_to_median = false;
  // A frame whose rotation moved faster than this from the last accepted
  // frame is an implausible jump and treated as lost (degrees per second).
  double max_rotation_speed_deg = 600.0;
  // Runs of lost frames up to this long are interpolated (seconds).
  double max_gap_seconds = 0.25;
  // Longer runs: "split" (each part of at least min_segment_seconds becomes
  // <name>_part<k>, with its stretch of audio) or "drop" (the clip is skipped).
  std::string long_gap = "split";
  double min_segment_seconds = 1.0;
  // The audio and the video may differ by this much (seconds); more is an
  // error. The motion follows the audio: round(duration x 25) frames.
  double max_av_mismatch_seconds = 0.2;
  // Savitzky-Golay windows (frames at 25 fps, odd; 1 = off) and the
  // polynomial order: expression and jaw, and the neck (in the tangent space
  // at the clip's mean rotation).
  int64_t smooth_coefficients_window = 5;
  int64_t smooth_rotations_window = 9;
  int64_t smooth_order = 2;
  // MEAD: the camera view whose tracker files are imported.
  std::string mead_view = "front";

  template <typename V>
  void Fields(V& v) {
    v("neck_relative_to_median", neck_relative_to_median);
    v("max_rotation_speed_deg", max_rotation_speed_deg);
    v("max_gap_seconds", max_gap_seconds);
    v("long_gap", long_gap);
    v("min_segment_seconds", min_segment_seconds);
    v("max_av_mismatch_seconds", max_av_mismatch_seconds);
    v("smooth_coefficients_window", smooth_coefficients_window);
    v("smooth_rotations_window", smooth_rotations_window);
    v("smooth_order", smooth_order);
    v("mead_view", mead_view);
  }
  void Validate() const;
};

// One training clip made from (part of) a tracked video.
struct ConvertedClip {
  std::string suffix;        // "" or "_part<k>"
  flame::FlameSequence seq;  // 25 fps, float32
  std::vector<float> audio;  // 16 kHz mono, seq.frames() = round(duration x 25)
  double start_seconds = 0;  // where the part starts in the video
};

// What happened to one tracked video.
struct ConversionReport {
  int64_t frames = 0;       // source frames
  int64_t lost = 0;         // flagged by the tracker or non-finite
  int64_t jumps = 0;        // rejected as implausible jumps
  int64_t filled = 0;       // lost or rejected frames interpolated
  int64_t long_gaps = 0;    // runs longer than max_gap_seconds
  int64_t short_parts = 0;  // parts dropped as shorter than min_segment_seconds
  bool dropped = false;     // long_gap = "drop" and a long gap was found
};

// Converts one tracked video with its audio (16 kHz mono) into clips. Throws
// when every frame is lost or the audio and video durations differ by more
// than max_av_mismatch_seconds; returns no clip when the clip was dropped
// (see the report).
std::vector<ConvertedClip> ConvertTracking(const TrackedFrames& frames,
                                           const std::vector<float>& audio,
                                           const ImportConfig& config, ConversionReport* report);

}  // namespace ethead::tracking

#endif  // ETHEAD_TRACKING_TRACKER_IMPORT_H_
