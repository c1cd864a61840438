#include "ethead/render/preview.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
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

bool WritePreviewVideo(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces,
                       const PreviewOptions& options) {
  ETHEAD_CHECK(options.fps > 0, "WritePreviewVideo: fps must be positive, got ", options.fps);
  if (!options.audio.empty())
    ETHEAD_CHECK(std::filesystem::exists(options.audio), options.audio, ": audio file not found");
  const std::string parent = std::filesystem::path(path).parent_path().string();
  if (!parent.empty()) io::MakeDirs(parent);
  const int views = options.view == View::kBoth ? 2 : 1;
  const std::string silent = path + ".video-tmp.mp4";
  {
    cv::VideoWriter writer(silent, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), options.fps,
                           cv::Size(options.size * views, options.size));
    ETHEAD_CHECK(writer.isOpened(), path,
                 ": OpenCV cannot open an MPEG-4 video writer (is "
                 "OpenCV built with FFmpeg?)");
    try {
      RenderSequence(vertices, faces, options,
                     [&](int64_t, const at::Tensor& rgb) { writer.write(ToBgr(rgb)); });
    } catch (...) {
      writer.release();
      std::filesystem::remove(silent);
      throw;
    }
  }
  bool muxed = options.audio.empty();
  if (!options.audio.empty()) {
    if (!FfmpegAvailable()) {
      spdlog::warn(
          "ffmpeg is not installed: {} has no sound. Mux it later with: ffmpeg -i {} -i "
          "{} -c:v copy -c:a aac -shortest out.mp4",
          path, path, options.audio);
    } else {
      const std::string tmp = path + ".mux-tmp.mp4";
      const int rc =
          RunQuiet("ffmpeg -y -loglevel error -i " + ShellQuote(silent) + " -i " +
                   ShellQuote(options.audio) +
                   " -map 0:v:0 -map 1:a:0 -c:v copy -c:a aac -shortest " + ShellQuote(tmp));
      if (rc == 0) {
        std::filesystem::rename(tmp, path);
        std::filesystem::remove(silent);
        muxed = true;
      } else {
        std::filesystem::remove(tmp);
        spdlog::warn("ffmpeg could not mux {} into {} (exit {}): the video has no sound",
                     options.audio, path, rc);
      }
    }
  }
  if (std::filesystem::exists(silent)) std::filesystem::rename(silent, path);
  return muxed;
}

}  // namespace ethead::render
