#include "ethead/render/preview.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::render {
namespace {

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

int RunQuiet(const std::string& cmd) {
  const int status = std::system((cmd + " >/dev/null 2>&1").c_str());
  return status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

cv::Mat ToBgr(const at::Tensor& rgb) {
  at::Tensor c = rgb.to(at::kCPU, at::kByte).contiguous();
  cv::Mat view(static_cast<int>(c.size(0)), static_cast<int>(c.size(1)), CV_8UC3, c.data_ptr());
  cv::Mat bgr;
  cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

}  // namespace

bool FfmpegAvailable() { return RunQuiet("ffmpeg -version") == 0; }

void RenderSequence(const at::Tensor& vertices, const at::Tensor& faces,
                    const PreviewOptions& options,
                    const std::function<void(int64_t t, const at::Tensor& rgb)>& sink) {
  ETHEAD_CHECK(vertices.dim() == 3 && vertices.size(2) == 3 && vertices.size(0) > 0,
               "RenderSequence: vertices must be (T, V, 3) with T > 0, got ", vertices.sizes());
  ETHEAD_CHECK(options.size >= 16 && options.size <= 4096, "RenderSequence: size ", options.size,
               " outside [16, 4096]");
  c10::InferenceMode guard;
  std::vector<View> views;
  if (options.view == View::kBoth) {
    views = {View::kFront, View::kSide};
  } else {
    views = {options.view};
  }
  std::vector<Camera> cameras;
  for (View v : views) cameras.push_back(FitCamera(vertices, v));
  MeshRenderer renderer(options.size, options.size);
  spdlog::debug("rendering with {}", renderer.Description());
  const at::Tensor ambient = renderer.AmbientOcclusion(
      options.occlusion_reference.defined() ? options.occlusion_reference : vertices[0], faces);
  const int64_t T = vertices.size(0);
  Progress progress("rendering", T, "frames");
  for (int64_t t = 0; t < T; ++t) {
    std::vector<at::Tensor> parts;
    for (const Camera& c : cameras)
      parts.push_back(renderer.Render(vertices[t], faces, c, ambient));
    sink(t, parts.size() == 1 ? parts[0] : at::cat(parts, 1));
    progress.Advance();
  }
  progress.Finish();
}

void WritePng(const std::string& path, const at::Tensor& rgb) {
  ETHEAD_CHECK(rgb.dim() == 3 && rgb.size(2) == 3, "WritePng: expected (H, W, 3), got ",
               rgb.sizes());
  std::vector<uchar> bytes;
  ETHEAD_CHECK(cv::imencode(".png", ToBgr(rgb), bytes), path, ": PNG encoding failed");
  io::WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

void ValidatePreviewOptions(const PreviewOptions& options) {
  ETHEAD_CHECK(options.size >= 16 && options.size <= 4096, "video size ", options.size,
               " pixels is outside [16, 4096]");
  ETHEAD_CHECK(std::isfinite(options.fps) && options.fps > 0 && options.fps <= 1000,
               "video frame rate ", options.fps, " is outside (0, 1000] fps");
  if (!options.audio.empty()) io::CheckInputFile(options.audio);
}

int64_t CountVideoFrames(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::file_size(path, ec) == 0 || ec) return -1;
  cv::VideoCapture cap(path);
  if (!cap.isOpened()) return -1;
  int64_t n = 0;
  cv::Mat frame;
  while (cap.read(frame)) ++n;  // decodes every frame: proves the stream whole
  return n;
}

bool WritePreviewVideo(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces,
                       const PreviewOptions& options) {
  ValidatePreviewOptions(options);
  ETHEAD_CHECK(vertices.dim() == 3 && vertices.size(2) == 3 && vertices.size(0) > 0, path,
               ": vertices must be (T, V, 3) with T > 0, got ", vertices.sizes());
  const std::string parent = std::filesystem::path(path).parent_path().string();
  if (!parent.empty()) io::MakeDirs(parent);
  io::CheckOutputFile(path);
  const int views = options.view == View::kBoth ? 2 : 1;
  const int64_t frames = vertices.size(0);
  // Temporaries beside the output, ending in .mp4 (OpenCV and ffmpeg pick the
  // container from the extension), removed on every way out.
  const std::string stem = path + ".tmp-" + std::to_string(::getpid());
  const std::string silent = stem + "-video.mp4", muxed_tmp = stem + "-mux.mp4";
  struct Cleanup {
    std::vector<std::string> paths;
    ~Cleanup() {
      std::error_code ec;
      for (const auto& p : paths) std::filesystem::remove(p, ec);
    }
  } cleanup{{silent, muxed_tmp}};
  {
    cv::VideoWriter writer(silent, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), options.fps,
                           cv::Size(options.size * views, options.size));
    ETHEAD_CHECK(writer.isOpened(), path, ": OpenCV cannot open an MPEG-4 video writer for '",
                 silent, "' (", options.size * views, "x", options.size, " at ", options.fps,
                 " fps; is OpenCV built with FFmpeg?)");
    RenderSequence(vertices, faces, options,
                   [&](int64_t, const at::Tensor& rgb) { writer.write(ToBgr(rgb)); });
    writer.release();
  }
  // OpenCV reports no write error (a full disk leaves a file without its moov
  // atom): success only for a video that opens and holds every frame.
  const int64_t written = CountVideoFrames(silent);
  ETHEAD_CHECK(written == frames, path, ": the encoded video is unreadable or incomplete (",
               written < 0 ? std::string("cannot be opened")
                           : std::to_string(written) + " of " + std::to_string(frames) + " frames",
               "; disk full?)");
  bool muxed = options.audio.empty();
  std::string result = silent;
  if (!options.audio.empty()) {
    if (!FfmpegAvailable()) {
      spdlog::warn(
          "ffmpeg is not installed: {} has no sound. Mux it later with: ffmpeg -i {} -i "
          "{} -c:v copy -c:a aac -shortest out.mp4",
          path, path, options.audio);
    } else {
      const int rc =
          RunQuiet("ffmpeg -y -loglevel error -i " + ShellQuote(silent) + " -i " +
                   ShellQuote(options.audio) +
                   " -map 0:v:0 -map 1:a:0 -c:v copy -c:a aac -shortest " + ShellQuote(muxed_tmp));
      // -shortest may end the video with the audio, a frame or two early.
      const int64_t n = rc == 0 ? CountVideoFrames(muxed_tmp) : -1;
      if (rc == 0 && n > 0 && n >= frames - 2) {
        result = muxed_tmp;
        muxed = true;
      } else {
        spdlog::warn("ffmpeg could not mux {} into {} (exit {}, {} frames): the video has no sound",
                     options.audio, path, rc, n);
      }
    }
  }
  ETHEAD_CHECK(std::rename(result.c_str(), path.c_str()) == 0, "cannot move '", result, "' to '",
               path, "': ", std::strerror(errno));
  return muxed;
}

std::vector<float> RoundedOcclusion(const at::Tensor& vertices, const at::Tensor& faces) {
  try {
    MeshRenderer renderer(16, 16);
    const at::Tensor ao =
        renderer.AmbientOcclusion(vertices, faces).to(at::kCPU, at::kFloat).contiguous();
    std::vector<float> values(ao.data_ptr<float>(), ao.data_ptr<float>() + ao.numel());
    for (float& x : values) x = std::round(x * 1000.0f) / 1000.0f;
    return values;
  } catch (const Error& e) {
    spdlog::warn("no ambient occlusion (this machine's OpenGL is unavailable: {})", e.what());
    return {};
  }
}

}  // namespace ethead::render
