// Preview videos of FLAME sequences: every frame's mesh rendered offscreen
// (MeshRenderer) from the front, the side or both side by side, encoded with
// OpenCV's VideoWriter (MPEG-4 in .mp4) and, when an audio file is given,
// muxed with it by the ffmpeg command-line tool (a warning, and a silent
// video, where ffmpeg is not installed).
#ifndef ETHEAD_RENDER_PREVIEW_H_
#define ETHEAD_RENDER_PREVIEW_H_

#include <ATen/core/Tensor.h>

#include <functional>
#include <string>
#include <vector>

#include "ethead/core/rates.h"
#include "ethead/render/mesh_renderer.h"

namespace ethead::render {

struct PreviewOptions {
  int size = 512;  // height of a view; each view is size x size pixels
  View view = View::kFront;
  double fps = kMotionFps;
  std::string audio;  // optional WAV/FLAC to mux
  // Mesh (V, 3) whose ambient occlusion shades every frame, typically the
  // model's template (closed mouth, so the inside of the mouth stays dark);
  // undefined: the first frame.
  at::Tensor occlusion_reference;
};

// The ambient occlusion (MeshRenderer::AmbientOcclusion) of one mesh
// (V, 3) as one value per vertex rounded to 1e-3, as `ethead view` pages
// shade with it; empty, with a warning, where this machine's OpenGL is
// unavailable.
std::vector<float> RoundedOcclusion(const at::Tensor& vertices, const at::Tensor& faces);

// Renders every frame of vertices (T, V, 3) with one camera per view fitted to
// the whole sequence (so the head does not jump) and passes the
// (size, size * views, 3) uint8 RGB image of frame t to `sink`.
void RenderSequence(const at::Tensor& vertices, const at::Tensor& faces,
                    const PreviewOptions& options,
                    const std::function<void(int64_t t, const at::Tensor& rgb)>& sink);

// Throws naming the bad value unless size is in [16, 4096], fps in (0, 1000]
// and the audio (when given) a regular file: callers check before any work.
void ValidatePreviewOptions(const PreviewOptions& options);

// Frames a video file decodes to (every frame read back), -1 when it cannot be
// opened: how a written video is checked before success is reported.
int64_t CountVideoFrames(const std::string& path);

// Writes the preview video of vertices (T, V, 3) to `path` (.mp4), atomically,
// and reads it back: throws unless every frame decodes (a full disk).
// Returns false when audio was requested but could not be muxed (ffmpeg
// missing or failing; the video is then written without sound and a warning
// logged).
bool WritePreviewVideo(const std::string& path, const at::Tensor& vertices, const at::Tensor& faces,
                       const PreviewOptions& options);

// (H, W, 3) uint8 RGB -> PNG file (atomic).
void WritePng(const std::string& path, const at::Tensor& rgb);

// Whether the `ffmpeg` command runs on this machine.
bool FfmpegAvailable();

}  // namespace ethead::render

#endif  // ETHEAD_RENDER_PREVIEW_H_
