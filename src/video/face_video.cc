#include "ethead/video/face_video.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>
#include <opencv2/videoio.hpp>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"

namespace ethead::video {
namespace {

cv::VideoCapture Open(const std::string& path) {
  ETHEAD_CHECK(std::filesystem::is_regular_file(path), path, ": video file does not exist");
  cv::VideoCapture cap;
  // Some FFmpeg failures throw inside OpenCV; turn them into our error.
  try {
    cap.open(path, cv::CAP_FFMPEG);
  } catch (const cv::Exception& e) {
    ETHEAD_FAIL(path, ": OpenCV cannot open the video: ", e.what());
  }
  ETHEAD_CHECK(cap.isOpened(), path,
               ": OpenCV cannot open the video (not a video file, or a codec its FFmpeg "
               "backend lacks)");
  return cap;
}

// Median of a non-empty list.
double Median(std::vector<double> v) {
  const size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  if (v.size() % 2 == 1) return v[m];
  const double hi = v[m];
  return 0.5 * (*std::max_element(v.begin(), v.begin() + m) + hi);
}

// One cascade per thread and file: CascadeClassifier is not safe to share.
cv::CascadeClassifier& Cascade(const std::string& file) {
  thread_local std::map<std::string, std::unique_ptr<cv::CascadeClassifier>> cache;
  auto& c = cache[file];
  if (!c) {
    ETHEAD_CHECK(std::filesystem::is_regular_file(file), file,
                 ": face detector cascade not found (Debian: apt-get install opencv-data, or "
                 "set the crop's cascade to a haarcascade_frontalface_*.xml)");
    auto cc = std::make_unique<cv::CascadeClassifier>();
    ETHEAD_CHECK(cc->load(file), file, ": not a Haar cascade OpenCV can load");
    c = std::move(cc);
  }
  return *c;
}

std::optional<Box> Detect(const cv::Mat& bgr, const FaceCropConfig& config) {
  const double scale = std::min(1.0, config.detect_width / bgr.cols);
  cv::Mat grey, small;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  if (scale < 1.0) {
    cv::resize(grey, small, cv::Size(), scale, scale, cv::INTER_AREA);
  } else {
    small = grey;
  }
  cv::equalizeHist(small, small);
  const int min_side =
      std::max(8, static_cast<int>(config.min_face * std::min(small.cols, small.rows)));
  std::vector<cv::Rect> faces;
  Cascade(config.cascade).detectMultiScale(small, faces, 1.1, 5, 0, cv::Size(min_side, min_side));
  if (faces.empty()) return std::nullopt;
  const cv::Rect best =
      *std::max_element(faces.begin(), faces.end(),
                        [](const cv::Rect& a, const cv::Rect& b) { return a.area() < b.area(); });
  Box b;
  b.cx = (best.x + best.width * 0.5) / scale;
  b.cy = (best.y + best.height * 0.5) / scale;
  b.size = std::max(best.width, best.height) / scale;
  return b;
}

}  // namespace

void FaceCropConfig::Validate() const {
  ETHEAD_CHECK(face_size >= 8 && face_size <= 1024, "face_size: expected 8..1024, got ", face_size);
  ETHEAD_CHECK(fps > 0 && std::isfinite(fps), "fps: expected > 0, got ", fps);
  ETHEAD_CHECK(crop == "centre" || crop == "detector",
               "crop: expected \"centre\" or \"detector\", got \"", crop, "\"");
  ETHEAD_CHECK(detect_width >= 64, "detect_width: expected >= 64, got ", detect_width);
  ETHEAD_CHECK(min_face > 0 && min_face < 1, "min_face: expected in (0, 1), got ", min_face);
  ETHEAD_CHECK(smooth_frames >= 1 && smooth_frames % 2 == 1,
               "smooth_frames: expected an odd number >= 1, got ", smooth_frames);
  ETHEAD_CHECK(box_scale >= 1 && box_scale <= 4, "box_scale: expected 1..4, got ", box_scale);
  if (crop == "detector") ETHEAD_CHECK(!cascade.empty(), "cascade: empty path");
}

Box CentreBox(int64_t width, int64_t height) {
  Box b;
  b.cx = width * 0.5;
  b.cy = height * 0.5;
  b.size = static_cast<double>(std::min(width, height));
  return b;
}

CropRect ClampBox(const Box& box, int64_t width, int64_t height) {
  CropRect r;
  r.side = std::clamp<int64_t>(std::llround(box.size), 1, std::min(width, height));
  r.x = std::clamp<int64_t>(std::llround(box.cx - r.side * 0.5), 0, width - r.side);
  r.y = std::clamp<int64_t>(std::llround(box.cy - r.side * 0.5), 0, height - r.side);
  return r;
}

std::vector<int64_t> ResampleIndices(const std::vector<double>& times, double period, double fps) {
  ETHEAD_CHECK(!times.empty(), "ResampleIndices: no source frames");
  ETHEAD_CHECK(period > 0 && fps > 0, "ResampleIndices: period ", period, " and fps ", fps,
               " must be positive");
  const double duration = times.back() + period;
  const auto count = static_cast<int64_t>(std::floor(duration * fps + 1e-6));
  std::vector<int64_t> out;
  out.reserve(std::max<int64_t>(count, 0));
  size_t i = 0;  // first source frame with time >= tau, advanced monotonically
  for (int64_t k = 0; k < count; ++k) {
    const double tau = static_cast<double>(k) / fps;
    while (i < times.size() && times[i] < tau) ++i;
    if (i == 0) {
      out.push_back(0);
    } else if (i == times.size()) {
      out.push_back(static_cast<int64_t>(times.size()) - 1);
    } else {
      // tau in (t[i-1], t[i]]: the nearer one, the earlier on a tie (within
      // 1 ns, so that rounding of i / rate does not decide exact ties).
      out.push_back(tau - times[i - 1] <= times[i] - tau + 1e-9 ? static_cast<int64_t>(i) - 1
                                                                : static_cast<int64_t>(i));
    }
  }
  return out;
}

std::vector<Box> SmoothBoxes(const std::vector<std::optional<Box>>& detections, int64_t window) {
  ETHEAD_CHECK(window >= 1 && window % 2 == 1, "SmoothBoxes: window must be odd, got ", window);
  const auto n = static_cast<int64_t>(detections.size());
  std::vector<std::optional<Box>> smooth(n);
  const int64_t h = window / 2;
  for (int64_t t = 0; t < n; ++t) {
    std::vector<double> cx, cy, size;
    for (int64_t u = std::max<int64_t>(0, t - h); u <= std::min(n - 1, t + h); ++u) {
      if (!detections[u]) continue;
      cx.push_back(detections[u]->cx);
      cy.push_back(detections[u]->cy);
      size.push_back(detections[u]->size);
    }
    if (cx.empty()) continue;
    smooth[t] = Box{Median(cx), Median(cy), Median(size)};
  }
  std::vector<Box> out(n);
  int64_t prev = -1;  // last frame with a value
  for (int64_t t = 0; t < n; ++t) {
    if (smooth[t]) {
      out[t] = *smooth[t];
      prev = t;
      continue;
    }
    int64_t next = t + 1;
    while (next < n && !smooth[next]) ++next;
    ETHEAD_CHECK(prev >= 0 || next < n, "SmoothBoxes: no frame has a detection");
    if (prev < 0) {
      out[t] = *smooth[next];
    } else if (next >= n || t - prev <= next - t) {
      out[t] = *smooth[prev];
    } else {
      out[t] = *smooth[next];
    }
  }
  return out;
}

const std::vector<std::string>& VideoFileExtensions() {
  static const std::vector<std::string> exts = {".mp4", ".mkv", ".avi", ".mov", ".webm", ".m4v"};
  return exts;
}

FaceVideo ReadFaceVideo(const std::string& path, const FaceCropConfig& config) {
  config.Validate();
  FaceVideo v;
  // Pass 1: timestamps (grab decodes but skips the colour conversion).
  std::vector<double> times;
  {
    cv::VideoCapture cap = Open(path);
    v.source_fps = cap.get(cv::CAP_PROP_FPS);
    if (!(v.source_fps > 0 && std::isfinite(v.source_fps))) v.source_fps = 0;
    v.width = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_WIDTH));
    v.height = static_cast<int64_t>(cap.get(cv::CAP_PROP_FRAME_HEIGHT));
    while (cap.grab()) times.push_back(cap.get(cv::CAP_PROP_POS_MSEC) / 1000.0);
  }
  v.source_frames = static_cast<int64_t>(times.size());
  ETHEAD_CHECK(!times.empty(), path, ": no decodable video frames");
  ETHEAD_CHECK(v.width > 0 && v.height > 0, path, ": the video has no frame size");
  bool increasing = times.size() == 1 ? times[0] >= 0 : true;
  for (size_t i = 1; i < times.size() && increasing; ++i) increasing = times[i] > times[i - 1];
  double period = 0;
  if (v.source_fps > 0) period = 1.0 / v.source_fps;
  if (!increasing) {
    ETHEAD_CHECK(v.source_fps > 0, path,
                 ": the video has neither increasing frame times nor a frame rate");
    for (size_t i = 0; i < times.size(); ++i) times[i] = static_cast<double>(i) / v.source_fps;
    v.timestamps_from_rate = true;
  } else if (period <= 0) {
    ETHEAD_CHECK(times.size() > 1, path, ": one frame and no frame rate");
    std::vector<double> d;
    for (size_t i = 1; i < times.size(); ++i) d.push_back(times[i] - times[i - 1]);
    period = Median(d);
  }
  // Times relative to the first frame: a stream starting late starts at 0.
  const double t0 = times[0];
  for (double& t : times) t -= t0;
  v.source_index = ResampleIndices(times, period, config.fps);
  const auto frames = static_cast<int64_t>(v.source_index.size());
  ETHEAD_CHECK(frames > 0, path, ": shorter than one frame at ", config.fps, " fps");

  // Visits the selected source frames in order: fn(k, image) for every output
  // frame k (a source frame taken twice is visited twice).
  auto for_selected = [&](const std::function<void(int64_t, const cv::Mat&)>& fn) {
    cv::VideoCapture cap = Open(path);
    cv::Mat img;
    int64_t src = -1, k = 0;
    while (k < frames) {
      const int64_t want = v.source_index[k];
      while (src < want) {
        ETHEAD_CHECK(cap.grab(), path, ": frame ", src + 1, " decoded once but not again");
        ++src;
      }
      if (img.empty() || src != (k > 0 ? v.source_index[k - 1] : -1)) {
        ETHEAD_CHECK(cap.retrieve(img) && !img.empty(), path, ": cannot decode frame ", src);
        ETHEAD_CHECK(img.type() == CV_8UC3, path, ": expected 8-bit BGR frames, got type ",
                     img.type());
      }
      fn(k, img);
      ++k;
    }
  };

  std::vector<Box> boxes(frames, CentreBox(v.width, v.height));
  if (config.crop == "detector") {
    Cascade(config.cascade);  // a missing cascade fails before decoding
    std::vector<std::optional<Box>> det(frames);
    for_selected([&](int64_t k, const cv::Mat& img) { det[k] = Detect(img, config); });
    v.detected = std::count_if(det.begin(), det.end(), [](const auto& d) { return d.has_value(); });
    ETHEAD_CHECK(v.detected > 0, path, ": no face found in any of ", frames, " frames");
    boxes = SmoothBoxes(det, config.smooth_frames);
    for (Box& b : boxes) b.size *= config.box_scale;
  }
  const auto s = static_cast<int>(config.face_size);
  v.frames = at::empty({frames, s, s, 3}, at::kByte);
  v.crops.resize(frames);
  for_selected([&](int64_t k, const cv::Mat& img) {
    ETHEAD_CHECK(img.cols == v.width && img.rows == v.height, path, ": frame ", k,
                 " changes size to ", img.cols, "x", img.rows);
    const CropRect r = ClampBox(boxes[k], v.width, v.height);
    v.crops[k] = r;
    const cv::Mat roi = img(cv::Rect(static_cast<int>(r.x), static_cast<int>(r.y),
                                     static_cast<int>(r.side), static_cast<int>(r.side)));
    cv::Mat resized, rgb;
    cv::resize(roi, resized, cv::Size(s, s), 0, 0, r.side > s ? cv::INTER_AREA : cv::INTER_LINEAR);
    cv::Mat out(s, s, CV_8UC3, v.frames[k].data_ptr<uint8_t>());
    cv::cvtColor(resized, out, cv::COLOR_BGR2RGB);
  });
  return v;
}

}  // namespace ethead::video
