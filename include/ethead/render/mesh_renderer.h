// Offscreen OpenGL rendering of triangle meshes for preview videos: a real
// OpenGL 3.3 core pipeline (depth test, 4x multisampling, per-vertex normals,
// two directional lights and a depth cue) on an EGL context of Mesa's
// surfaceless platform, so it runs headless on a CPU machine (llvmpipe) or
// wherever EGL is available. Not thread-safe: one renderer per thread.
#ifndef ETHEAD_RENDER_MESH_RENDERER_H_
#define ETHEAD_RENDER_MESH_RENDERER_H_

#include <ATen/core/Tensor.h>

#include <array>
#include <memory>
#include <string>

namespace ethead::render {

enum class View { kFront, kSide, kBoth };

// "front" | "side" | "both"; throws naming the bad value.
View ParseView(const std::string& name);

// A perspective camera looking at `target` from `eye`.
struct Camera {
  std::array<float, 3> eye{0, 0, 1}, target{0, 0, 0}, up{0, 1, 0};
  float fov_deg = 20.0f;
  float near_plane = 0.05f, far_plane = 5.0f;
  // Depth cue: fragments `cue_start` behind the closest point of the subject
  // start to darken, reaching `cue_min` brightness `cue_range` further back.
  float cue_start = 0.0f, cue_range = 1.0f, cue_min = 0.35f;
};

// A camera that frames every vertex of `vertices` (N, 3) or (T, V, 3) from the
// front (+z, FLAME's facing direction) or from the subject's right side
// (-x, face to the right of the image). `view` must be kFront or kSide.
Camera FitCamera(const at::Tensor& vertices, View view, float fov_deg = 20.0f);

// Pixel coordinates (column, row from the top) of points (N, 3) seen by
// `camera` in a width x height image, (N, 2) float; for tests and overlays.
at::Tensor ProjectToPixels(const at::Tensor& points, const Camera& camera, int width, int height);

struct RenderStyle {
  std::array<float, 3> background{0.16f, 0.17f, 0.20f};  // linear RGB in [0, 1]
  std::array<float, 3> colour{0.95f, 0.78f, 0.66f};      // mesh albedo
};

class MeshRenderer {
 public:
  // Creates the EGL context and framebuffers; throws ethead::Error saying
  // what is missing when EGL or OpenGL 3.3 is not available.
  MeshRenderer(int width, int height, RenderStyle style = {});
  ~MeshRenderer();
  MeshRenderer(const MeshRenderer&) = delete;
  MeshRenderer& operator=(const MeshRenderer&) = delete;

  // vertices (V, 3) in metres, faces (F, 3) zero-based, any device/dtype;
  // ambient (V,) optional per-vertex ambient visibility in [0, 1] (see
  // AmbientOcclusion) darkens what is hidden, such as the inside of the mouth.
  // Returns the image as (height, width, 3) uint8 RGB, top row first.
  at::Tensor Render(const at::Tensor& vertices, const at::Tensor& faces, const Camera& camera,
                    const at::Tensor& ambient = {});

  // Per-vertex ambient visibility (V,) in [0, 1]: the cosine-weighted share
  // of `directions` directions around the mesh from which a vertex is seen,
  // from orthographic depth renders of `resolution` pixels. A cavity that is
  // closed in `vertices` (a mouth at rest) comes out dark.
  at::Tensor AmbientOcclusion(const at::Tensor& vertices, const at::Tensor& faces,
                              int directions = 64, int resolution = 256);

  int width() const;
  int height() const;
  // GL_RENDERER and GL_VERSION of the context, e.g. "llvmpipe (LLVM 15.0.6, 256 bits)".
  std::string Description() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Per-vertex normals (V, 3): area-weighted sums of the face normals, unit length.
at::Tensor VertexNormals(const at::Tensor& vertices, const at::Tensor& faces);

}  // namespace ethead::render

#endif  // ETHEAD_RENDER_MESH_RENDERER_H_
