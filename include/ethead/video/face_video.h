// Reading talking-head video for audio-visual pre-training: a clip decoded
// with OpenCV's cv::VideoCapture, resampled to 25 fps, the face region cut out
// and resized to a square of `face_size` pixels, as RGB frames.
//
// Resampling: output frame k stands for time k / fps and takes the source
// frame whose timestamp is nearest to it (the earlier one on a tie); source
// timestamps are the container's presentation times (CAP_PROP_POS_MSEC), or
// i / CAP_PROP_FPS where the container gives none that increase. The clip
// lasts until the last source frame's time plus one source frame period, and
// has floor(duration * fps + 1e-6) output frames. Frames are repeated (a
// slower source) or dropped (a faster one); nothing is interpolated.
//
// Crop: "centre" is the largest centred square (CelebV-HQ clips are face
// centred); "detector" runs OpenCV's Haar cascade frontal face detector on
// every output frame, smooths the box's centre and size over time with a
// moving median, fills frames without a detection from the nearest detected
// ones, enlarges the box by `box_scale` and clamps it into the image. A clip
// where the detector finds no face at all is an error (the cache writer
// reports and skips it).
#ifndef ETHEAD_VIDEO_FACE_VIDEO_H_
#define ETHEAD_VIDEO_FACE_VIDEO_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "ethead/core/rates.h"

namespace ethead::video {

// The Haar cascade Debian's `opencv-data` package installs.
inline constexpr const char* kDefaultFaceCascade =
    "/usr/share/opencv4/haarcascades/haarcascade_frontalface_default.xml";

struct FaceCropConfig {
  int64_t face_size = 112;      // output pixels (square)
  double fps = kMotionFps;      // output frame rate
  std::string crop = "centre";  // "centre" | "detector"
  // Detector settings (crop = "detector").
  std::string cascade = kDefaultFaceCascade;
  double detect_width = 320;  // frames are downscaled to this width for detection
  double min_face = 0.15;     // smallest face, as a fraction of the frame's shorter side
  int64_t smooth_frames = 9;  // moving-median window (output frames, odd)
  double box_scale = 1.5;     // the detected box is enlarged by this factor (chin, hair)

  template <typename V>
  void Fields(V& v) {
    v("face_size", face_size);
    v("fps", fps);
    v("crop", crop);
    v("cascade", cascade);
    v("detect_width", detect_width);
    v("min_face", min_face);
    v("smooth_frames", smooth_frames);
    v("box_scale", box_scale);
  }
  void Validate() const;  // names the bad field and value
};

// A square in source pixels: centre (cx, cy), side `size`.
struct Box {
  double cx = 0, cy = 0, size = 0;
};

// The largest centred square of a width x height image.
Box CentreBox(int64_t width, int64_t height);

// Integer crop rectangle of `box` clamped into the image (the side shrinks
// where the image is smaller, the square is shifted to stay inside):
// {x, y, side}.
struct CropRect {
  int64_t x = 0, y = 0, side = 0;
};
CropRect ClampBox(const Box& box, int64_t width, int64_t height);

// Indices of the source frames the output frames take (see above): for
// source timestamps `times` (seconds, increasing) and a source frame period
// `period` (seconds), the nearest source frame of each output time k / fps.
std::vector<int64_t> ResampleIndices(const std::vector<double>& times, double period, double fps);

// Detections per frame (nullopt: none) -> one box per frame: moving median of
// centre and size over `window` frames (odd) of the detected ones, frames
// without a detection take the value of the nearest detected frame. Throws
// when no frame has a detection.
std::vector<Box> SmoothBoxes(const std::vector<std::optional<Box>>& detections, int64_t window);

struct FaceVideo {
  at::Tensor frames;                  // (T, S, S, 3) uint8 RGB, S = face_size
  double source_fps = 0;              // the container's nominal rate (0: unknown)
  int64_t source_frames = 0;          // frames decoded
  int64_t width = 0, height = 0;      // source size
  std::vector<int64_t> source_index;  // (T,) source frame of each output frame
  std::vector<CropRect> crops;        // (T,) crop of each output frame, source pixels
  int64_t detected = 0;               // output frames with a detection (detector crop)
  bool timestamps_from_rate = false;  // true: i / fps, the container had no usable times
};

// Decodes `path` (any container OpenCV's FFmpeg backend reads). Errors name
// the file: cannot be opened, no decodable frames, no face (detector), shorter
// than one output frame.
FaceVideo ReadFaceVideo(const std::string& path, const FaceCropConfig& config);

// File extensions (lower case, with the dot) treated as video.
const std::vector<std::string>& VideoFileExtensions();

}  // namespace ethead::video

#endif  // ETHEAD_VIDEO_FACE_VIDEO_H_
