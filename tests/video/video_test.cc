// The video reader: 25 fps resampling against a brute-force nearest-frame
// reference, the centre crop's geometry and colour order on a video with
// known content written by OpenCV, the detector's smoothing, and the errors
// for unreadable input and missing audio (no temporary file left behind).
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/test_util.h"
#include "ethead/audio/write.h"
#include "ethead/core/error.h"
#include "ethead/video/clip_audio.h"
#include "ethead/video/face_video.h"

namespace ethead::video {
namespace {

namespace fs = std::filesystem;
using ethead::testing::TempDir;

// Brute force: the source frame of smallest |t_i - k / fps| (the first on a tie).
std::vector<int64_t> NearestReference(const std::vector<double>& times, int64_t count, double fps) {
  std::vector<int64_t> out;
  for (int64_t k = 0; k < count; ++k) {
    const double tau = k / fps;
    int64_t best = 0;
    for (size_t i = 1; i < times.size(); ++i)
      if (std::abs(times[i] - tau) < std::abs(times[best] - tau) - 1e-12) best = i;
    out.push_back(best);
  }
  return out;
}

void MatchesNearestFrameForConstantAndVariableRates() {
  for (double src : {30.0, 24.0, 50.0, 25.0, 12.5}) {
    std::vector<double> times;
    for (int i = 0; i < 77; ++i) times.push_back(i / src);
    const auto idx = ResampleIndices(times, 1 / src, 25.0);
    const auto count = static_cast<int64_t>(std::floor(77 / src * 25 + 1e-6));
    EXPECT_EQ(static_cast<int64_t>(idx.size()), count) << src;
    EXPECT_EQ(idx, NearestReference(times, count, 25.0)) << src;
  }
  // Variable frame rate: irregular gaps.
  std::vector<double> times = {0, 0.03, 0.05, 0.13, 0.14, 0.2, 0.31, 0.33, 0.4};
  const auto idx = ResampleIndices(times, 0.04, 25.0);
  EXPECT_EQ(idx.size(), 11u);  // (0.4 + 0.04) * 25 = 11
  EXPECT_EQ(idx, NearestReference(times, 11, 25.0));
}

void CentreBoxAndClamp() {
  const Box b = CentreBox(160, 120);
  const CropRect r = ClampBox(b, 160, 120);
  EXPECT_EQ(r.x, 20);
  EXPECT_EQ(r.y, 0);
  EXPECT_EQ(r.side, 120);
  const CropRect portrait = ClampBox(CentreBox(90, 200), 90, 200);
  EXPECT_EQ(portrait.x, 0);
  EXPECT_EQ(portrait.y, 55);
  EXPECT_EQ(portrait.side, 90);
  // A box reaching past the border is shifted inside, one larger than the image shrunk.
  const CropRect edge = ClampBox(Box{150, 10, 40}, 160, 120);
  EXPECT_EQ(edge.x, 120);
  EXPECT_EQ(edge.y, 0);
  EXPECT_EQ(edge.side, 40);
  EXPECT_EQ(ClampBox(Box{80, 60, 500}, 160, 120).side, 120);
}

void MedianRemovesOutliersAndFillsGaps() {
  std::vector<std::optional<Box>> det(12, Box{50, 40, 30});
  det[3] = Box{90, 5, 80};  // one wild detection
  det[7] = det[8] = det[9] = std::nullopt;
  det[0] = std::nullopt;
  const auto s = SmoothBoxes(det, 5);
  ASSERT_EQ(s.size(), 12u);
  for (const Box& b : s) {
    EXPECT_DOUBLE_EQ(b.cx, 50);
    EXPECT_DOUBLE_EQ(b.cy, 40);
    EXPECT_DOUBLE_EQ(b.size, 30);
  }
  // A slow drift passes through the median unchanged.
  std::vector<std::optional<Box>> drift;
  for (int i = 0; i < 9; ++i) drift.push_back(Box{10.0 + i, 20, 30});
  const auto d = SmoothBoxes(drift, 3);
  for (int i = 1; i < 8; ++i) EXPECT_DOUBLE_EQ(d[i].cx, 10.0 + i);
  EXPECT_THROW(SmoothBoxes(std::vector<std::optional<Box>>(4), 3), Error);
}

// A 160 x 120 video at 30 fps: frame i shows i as 6 binary blocks (white =
// 1) in the centre square, and a red patch at columns 30..44, rows 96..110.
void WriteCodedVideo(const std::string& path, int frames) {
  cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(160, 120));
  ASSERT_TRUE(w.isOpened());
  for (int i = 0; i < frames; ++i) {
    cv::Mat img(120, 160, CV_8UC3, cv::Scalar(40, 40, 40));
    for (int bit = 0; bit < 6; ++bit) {
      const int x = 28 + bit * 18, y = 20;
      const uchar v = (i >> bit) & 1 ? 255 : 0;
      cv::rectangle(img, cv::Rect(x, y, 16, 16), cv::Scalar(v, v, v), cv::FILLED);
    }
    cv::rectangle(img, cv::Rect(30, 96, 15, 15), cv::Scalar(0, 0, 255), cv::FILLED);  // BGR red
    w.write(img);
  }
}

int DecodeCode(const at::Tensor& rgb, double scale) {  // (S, S, 3) of the centre crop
  int code = 0;
  for (int bit = 0; bit < 6; ++bit) {
    const int x = static_cast<int>((28 + bit * 18 + 8 - 20) * scale);
    const int y = static_cast<int>((20 + 8) * scale);
    if (rgb[y][x][1].item<int>() > 128) code |= 1 << bit;
  }
  return code;
}

void PicksTheNearestSourceFramesAndCropsTheCentre() {
  TempDir dir;
  const std::string path = dir / "coded.avi";
  WriteCodedVideo(path, 45);
  FaceCropConfig config;
  config.face_size = 60;
  const FaceVideo v = ReadFaceVideo(path, config);
  EXPECT_EQ(v.source_frames, 45);
  EXPECT_EQ(v.width, 160);
  EXPECT_EQ(v.height, 120);
  ASSERT_EQ(v.frames.size(0), 37);  // floor(1.5 s x 25)
  EXPECT_EQ(v.frames.size(1), 60);
  EXPECT_EQ(v.frames.size(3), 3);
  for (int64_t k = 0; k < 37; ++k) {
    const int expected = static_cast<int>(std::lround(k * 30.0 / 25.0));  // 1.2 k never ties
    EXPECT_EQ(v.source_index[k], expected) << k;
    EXPECT_EQ(DecodeCode(v.frames[k], 0.5), expected) << k;
    EXPECT_EQ(v.crops[k].x, 20);
    EXPECT_EQ(v.crops[k].side, 120);
  }
  // The red patch: source (37, 103) -> crop ((37 - 20) / 2, 103 / 2), in RGB order.
  const at::Tensor px = v.frames[10][51][8].to(at::kInt);
  EXPECT_GT(px[0].item<int>(), 180);
  EXPECT_LT(px[2].item<int>(), 80);
}

void DetectorFindsNoFaceInAPattern() {
  ASSERT_TRUE(fs::exists(kDefaultFaceCascade))
      << kDefaultFaceCascade << " missing: install opencv-data (scripts/setup.sh)";
  TempDir dir;
  const std::string path = dir / "coded.avi";
  WriteCodedVideo(path, 20);
  FaceCropConfig config;
  config.crop = "detector";
  try {
    ReadFaceVideo(path, config);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no face found"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

// A drawn frontal face (skin ellipse, dark eyes and brows, nose, mouth), which
// OpenCV's Haar cascade detects, of side `s` centred at (cx, cy).
void DrawFace(cv::Mat& img, int cx, int cy, int s) {
  cv::ellipse(img, {cx, cy}, {s * 42 / 100, s * 55 / 100}, 0, 0, 360, cv::Scalar(150, 170, 210),
              cv::FILLED);
  for (int side : {-1, 1}) {
    const cv::Point eye(cx + side * s * 18 / 100, cy - s * 12 / 100);
    cv::ellipse(img, eye, {s / 10, s / 20}, 0, 0, 360, cv::Scalar(60, 60, 70), cv::FILLED);
    cv::circle(img, eye, s * 35 / 1000, cv::Scalar(20, 20, 20), cv::FILLED);
    cv::line(img, {cx + side * s * 8 / 100, cy - s * 24 / 100},
             {cx + side * s * 30 / 100, cy - s * 25 / 100}, cv::Scalar(40, 50, 60), 4);
  }
  cv::line(img, {cx, cy - s * 5 / 100}, {cx, cy + s * 12 / 100}, cv::Scalar(120, 140, 180), 3);
  cv::ellipse(img, {cx, cy + s / 4}, {s * 14 / 100, s / 25}, 0, 0, 360, cv::Scalar(70, 70, 150),
              cv::FILLED);
}

// The face moves right by 2 px a source frame; source frames 10..14 show no
// face. The smoothed crop follows it, and frames without a face are filled.
void DetectorFollowsAMovingFace() {
  TempDir dir;
  const std::string path = dir / "face.avi";
  {
    cv::VideoWriter w(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 30.0, cv::Size(320, 240));
    ASSERT_TRUE(w.isOpened());
    for (int i = 0; i < 45; ++i) {
      cv::Mat img(240, 320, CV_8UC3, cv::Scalar(50, 60, 70));
      if (i < 10 || i > 14) DrawFace(img, 110 + 2 * i, 120, 100);
      cv::GaussianBlur(img, img, {0, 0}, 2.0);
      w.write(img);
    }
  }
  FaceCropConfig config;
  config.crop = "detector";
  config.face_size = 48;
  const FaceVideo v = ReadFaceVideo(path, config);
  ASSERT_EQ(v.frames.size(0), 37);
  EXPECT_GE(v.detected, 30);
  EXPECT_LE(v.detected, 33);  // the output frames that take a source frame without a face
  for (int64_t k = 0; k < 37; ++k) {
    const double cx = 110 + 2 * v.source_index[k];
    const CropRect& r = v.crops[k];
    EXPECT_NEAR(r.x + r.side / 2.0, cx, 10) << k;
    EXPECT_NEAR(r.y + r.side / 2.0, 120, 10) << k;
    EXPECT_GE(r.side, 140) << k;  // the face's box (about 125 px) enlarged 1.5 x, within 240
    EXPECT_LE(r.side, 240) << k;
  }
}

void UnreadableFilesNameTheFile() {
  TempDir dir;
  const std::string junk = dir / "junk.mp4";
  std::ofstream(junk) << std::string(5000, 'x');
  try {
    ReadFaceVideo(junk, FaceCropConfig{});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(junk), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadFaceVideo(dir / "missing.mp4", FaceCropConfig{}), Error);
  FaceCropConfig bad;
  bad.crop = "middle";
  EXPECT_THROW(bad.Validate(), Error);
}

// One process for the fast checks (each ctest test is a process of its own).
TEST(VideoGeometry, ResamplingCropAndSmoothing) {
  {
    SCOPED_TRACE("MatchesNearestFrameForConstantAndVariableRates");
    MatchesNearestFrameForConstantAndVariableRates();
  }
  {
    SCOPED_TRACE("CentreBoxAndClamp");
    CentreBoxAndClamp();
  }
  {
    SCOPED_TRACE("MedianRemovesOutliersAndFillsGaps");
    MedianRemovesOutliersAndFillsGaps();
  }
}

// One process for the fast checks (each ctest test is a process of its own).
TEST(VideoRead, CodedVideoDetectorAndBadFiles) {
  {
    SCOPED_TRACE("PicksTheNearestSourceFramesAndCropsTheCentre");
    PicksTheNearestSourceFramesAndCropsTheCentre();
  }
  {
    SCOPED_TRACE("DetectorFindsNoFaceInAPattern");
    DetectorFindsNoFaceInAPattern();
  }
  {
    SCOPED_TRACE("DetectorFollowsAMovingFace");
    DetectorFollowsAMovingFace();
  }
  {
    SCOPED_TRACE("UnreadableFilesNameTheFile");
    UnreadableFilesNameTheFile();
  }
}

TEST(VideoAudio, SidecarFirstThenFfmpegAndNoTemporaryFileLeft) {
  if (!ethead::testing::HaveProgram("ffmpeg")) GTEST_SKIP() << "ffmpeg not installed";
  TempDir dir, tmp;
  setenv("TMPDIR", tmp.path().c_str(), 1);
  const std::string silent = dir / "silent.avi";
  WriteCodedVideo(silent, 30);
  try {
    LoadClipAudio(silent);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no audio track"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(silent), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::is_empty(tmp.path()));
  // A 44.1 kHz stereo 440 Hz tone muxed in: extracted, mixed and resampled to 16 kHz.
  std::vector<float> tone(44100);
  for (size_t i = 0; i < tone.size(); ++i) tone[i] = 0.5f * std::sin(2 * M_PI * 440 * i / 44100.0);
  audio::WriteWav16(dir / "tone.wav", tone, 44100);
  const std::string muxed = dir / "muxed.mkv";
  ASSERT_TRUE(ethead::testing::Succeeded(
      ethead::testing::RunCommand("ffmpeg -nostdin -loglevel error -y -i " + silent + " -i " +
                                  (dir / "tone.wav") + " -c:v copy -c:a flac -ac 2 " + muxed)));
  const ClipAudio a = LoadClipAudio(muxed);
  EXPECT_NEAR(static_cast<double>(a.samples.size()), 16000, 400);
  int crossings = 0;
  for (size_t i = 1; i < a.samples.size(); ++i)
    crossings += (a.samples[i - 1] < 0) != (a.samples[i] < 0);
  EXPECT_NEAR(crossings / (a.samples.size() / 16000.0), 880, 20);  // 2 per period
  EXPECT_NE(a.source.find("ffmpeg"), std::string::npos);
  EXPECT_TRUE(fs::is_empty(tmp.path()));
  // A sidecar wins over the track.
  audio::WriteWav16(dir / "muxed.wav", std::vector<float>(8000, 0.1f), 16000);
  EXPECT_EQ(LoadClipAudio(muxed).samples.size(), 8000u);
  unsetenv("TMPDIR");
}

}  // namespace
}  // namespace ethead::video
