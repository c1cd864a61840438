#include "ethead/render/mesh_renderer.h"

#define GL_GLEXT_PROTOTYPES
#include <ATen/ATen.h>
#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "ethead/core/error.h"

namespace ethead::render {
namespace {

using Mat4 = std::array<float, 16>;  // column-major, as OpenGL wants
using Vec3 = std::array<float, 3>;

Vec3 Sub(Vec3 a, Vec3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec3 Normalize(Vec3 a) {
  const float n = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  return {a[0] / n, a[1] / n, a[2] / n};
}
Vec3 Cross(Vec3 a, Vec3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
float Dot(Vec3 a, Vec3 b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

Mat4 LookAt(const Camera& c) {
  const Vec3 f = Normalize(Sub(c.target, c.eye));
  const Vec3 s = Normalize(Cross(f, c.up));
  const Vec3 u = Cross(s, f);
  return {s[0], u[0], -f[0], 0, s[1],           u[1],           -f[1],         0,
          s[2], u[2], -f[2], 0, -Dot(s, c.eye), -Dot(u, c.eye), Dot(f, c.eye), 1};
}

Mat4 Perspective(const Camera& c, float aspect) {
  const float t = 1.0f / std::tan(c.fov_deg * 3.14159265f / 360.0f);
  const float n = c.near_plane, f = c.far_plane;
  return {t / aspect,          0, 0, 0, 0, t, 0, 0, 0, 0, (f + n) / (n - f), -1, 0, 0,
          2 * f * n / (n - f), 0};
}

Mat4 MatMul(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 4; ++k) r[j * 4 + i] += a[k * 4 + i] * b[j * 4 + k];
  return r;
}

const char* kVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in float a_ambient;
uniform mat4 u_view;
uniform mat4 u_proj;
out vec3 v_pos;
out vec3 v_normal;
out float v_ambient;
void main() {
  v_ambient = a_ambient;
  vec4 p = u_view * vec4(a_pos, 1.0);
  v_pos = p.xyz;
  v_normal = mat3(u_view) * a_normal;
  gl_Position = u_proj * p;
}
)";

const char* kFragmentShader = R"(#version 330 core
in vec3 v_pos;
in vec3 v_normal;
in float v_ambient;
uniform vec3 u_colour;
uniform vec3 u_cue;  // start, range, minimum brightness
out vec4 frag;
void main() {
  vec3 n = normalize(v_normal);
  if (!gl_FrontFacing) n = -n;
  vec3 v = normalize(-v_pos);
  vec3 key = normalize(vec3(-0.45, 0.55, 0.70));
  vec3 fill = normalize(vec3(0.70, 0.05, 0.45));
  float diffuse = 0.70 * max(dot(n, key), 0.0) + 0.25 * max(dot(n, fill), 0.0);
  float spec = pow(max(dot(n, normalize(key + v)), 0.0), 40.0);
  float depth = clamp((-v_pos.z - u_cue.x) / u_cue.y, 0.0, 1.0);
  float cue = mix(1.0, u_cue.z, depth);
  float occ = mix(0.12, 1.0, clamp(v_ambient, 0.0, 1.0));
  vec3 c = u_colour * (0.22 + diffuse) * cue * occ + vec3(0.10 * spec * cue * occ);
  if (!gl_FrontFacing) c *= 0.35;  // looking at the inside of the surface
  frag = vec4(clamp(c, 0.0, 1.0), 1.0);
}
)";

const char* kDepthVertexShader = R"(#version 330 core
layout(location = 0) in vec3 a_pos;
uniform mat4 u_mvp;
void main() { gl_Position = u_mvp * vec4(a_pos, 1.0); }
)";

const char* kDepthFragmentShader = R"(#version 330 core
out vec4 frag;
void main() { frag = vec4(1.0); }
)";

GLuint Compile(GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[2048];
    glGetShaderInfoLog(s, sizeof(log), nullptr, log);
    ETHEAD_FAIL("MeshRenderer: shader compilation failed: ", log);
  }
  return s;
}

GLuint Link(const char* vertex, const char* fragment) {
  GLuint p = glCreateProgram();
  GLuint vs = Compile(GL_VERTEX_SHADER, vertex);
  GLuint fs = Compile(GL_FRAGMENT_SHADER, fragment);
  glAttachShader(p, vs);
  glAttachShader(p, fs);
  glLinkProgram(p);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  ETHEAD_CHECK(ok, "MeshRenderer: shader program failed to link");
  return p;
}

}  // namespace

View ParseView(const std::string& name) {
  if (name == "front") return View::kFront;
  if (name == "side") return View::kSide;
  if (name == "both") return View::kBoth;
  ETHEAD_FAIL("unknown view '", name, "' (expected front, side or both)");
}

Camera FitCamera(const at::Tensor& vertices, View view, float fov_deg) {
  ETHEAD_CHECK(view != View::kBoth, "FitCamera: one camera per view (front or side)");
  ETHEAD_CHECK(vertices.size(-1) == 3 && vertices.numel() > 0,
               "FitCamera: expected vertices (..., 3), got ", vertices.sizes());
  at::Tensor v = vertices.reshape({-1, 3}).to(at::kCPU, at::kFloat);
  at::Tensor lo = std::get<0>(v.min(0)), hi = std::get<0>(v.max(0));
  at::Tensor c = (lo + hi) * 0.5;
  const float r = ((hi - lo) * 0.5).norm().item<float>();
  Camera cam;
  cam.fov_deg = fov_deg;
  cam.target = {c[0].item<float>(), c[1].item<float>(), c[2].item<float>()};
  const float dist = r / std::sin(fov_deg * 3.14159265f / 360.0f) * 1.02f;
  cam.eye = cam.target;
  if (view == View::kFront) {
    cam.eye[2] += dist;
  } else {
    cam.eye[0] -= dist;
  }
  cam.near_plane = std::max(0.01f, dist - 2 * r);
  cam.far_plane = dist + 2 * r;
  // The subject's extent along the viewing direction sets the depth cue.
  const float extent =
      view == View::kFront ? (hi[2] - lo[2]).item<float>() : (hi[0] - lo[0]).item<float>();
  cam.cue_start = dist - extent * 0.5f;
  cam.cue_range = extent * 0.6f;
  return cam;
}

at::Tensor ProjectToPixels(const at::Tensor& points, const Camera& camera, int width, int height) {
  ETHEAD_CHECK(points.dim() == 2 && points.size(1) == 3, "ProjectToPixels: expected (N, 3), got ",
               points.sizes());
  const Mat4 m = MatMul(Perspective(camera, static_cast<float>(width) / height), LookAt(camera));
  at::Tensor mt = at::from_blob(const_cast<float*>(m.data()), {4, 4}, at::kFloat).t().clone();
  at::Tensor p = points.to(at::kCPU, at::kFloat);
  at::Tensor h = at::cat({p, at::ones({p.size(0), 1})}, 1);
  at::Tensor clip = at::matmul(h, mt.t());
  at::Tensor ndc = clip.slice(1, 0, 2) / clip.slice(1, 3, 4);
  at::Tensor col = (ndc.select(1, 0) + 1) * 0.5 * width;
  at::Tensor row = (1 - ndc.select(1, 1)) * 0.5 * height;
  return at::stack({col, row}, 1);
}

at::Tensor VertexNormals(const at::Tensor& vertices, const at::Tensor& faces) {
  at::Tensor v = vertices.to(at::kFloat);
  at::Tensor f = faces.to(v.device(), at::kLong);
  at::Tensor a = v.index_select(0, f.select(1, 0)), b = v.index_select(0, f.select(1, 1)),
             c = v.index_select(0, f.select(1, 2));
  at::Tensor fn = at::cross(b - a, c - a, 1);  // length = 2 * area
  at::Tensor n = at::zeros_like(v);
  for (int k = 0; k < 3; ++k) n.index_add_(0, f.select(1, k), fn);
  return n / n.norm(2, 1, true).clamp_min(1e-20);
}

struct MeshRenderer::Impl {
  int width = 0, height = 0;
  RenderStyle style;
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  GLuint msaa_fbo = 0, msaa_colour = 0, msaa_depth = 0, fbo = 0, colour = 0;
  GLuint program = 0, vao = 0, vbo[3] = {0, 0, 0}, ebo = 0;
  GLuint depth_program = 0, ao_fbo = 0, ao_colour = 0, ao_depth = 0;
  int ao_resolution = 0;

  void MakeCurrent() {
    ETHEAD_CHECK(eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context),
                 "MeshRenderer: eglMakeCurrent failed (0x", std::hex, eglGetError(), ")");
  }
};

MeshRenderer::MeshRenderer(int width, int height, RenderStyle style) : impl_(new Impl) {
  ETHEAD_CHECK(width > 0 && height > 0 && width <= 8192 && height <= 8192,
               "MeshRenderer: bad image size ", width, "x", height);
  Impl& s = *impl_;
  s.width = width;
  s.height = height;
  s.style = style;
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  ETHEAD_CHECK(get_display,
               "MeshRenderer: EGL lacks eglGetPlatformDisplayEXT (install "
               "libegl-mesa0 for Mesa's surfaceless platform)");
  s.display = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  EGLint major = 0, minor = 0;
  ETHEAD_CHECK(s.display != EGL_NO_DISPLAY && eglInitialize(s.display, &major, &minor),
               "MeshRenderer: no EGL display on the surfaceless platform (0x", std::hex,
               eglGetError(), "); install libegl-mesa0");
  ETHEAD_CHECK(eglBindAPI(EGL_OPENGL_API), "MeshRenderer: EGL cannot bind desktop OpenGL");
  const EGLint config_attrs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE,
                                 EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint n = 0;
  eglChooseConfig(s.display, config_attrs, &config, 1, &n);
  const EGLint ctx_attrs[] = {EGL_CONTEXT_MAJOR_VERSION,
                              3,
                              EGL_CONTEXT_MINOR_VERSION,
                              3,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK,
                              EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                              EGL_NONE};
  s.context =
      eglCreateContext(s.display, n > 0 ? config : EGL_NO_CONFIG_KHR, EGL_NO_CONTEXT, ctx_attrs);
  ETHEAD_CHECK(s.context != EGL_NO_CONTEXT,
               "MeshRenderer: cannot create an OpenGL 3.3 core "
               "context (0x",
               std::hex, eglGetError(), ")");
  s.MakeCurrent();

  // A 4x multisampled framebuffer, resolved into a plain one for reading.
  glGenFramebuffers(1, &s.msaa_fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, s.msaa_fbo);
  glGenRenderbuffers(1, &s.msaa_colour);
  glBindRenderbuffer(GL_RENDERBUFFER, s.msaa_colour);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_RGBA8, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, s.msaa_colour);
  glGenRenderbuffers(1, &s.msaa_depth);
  glBindRenderbuffer(GL_RENDERBUFFER, s.msaa_depth);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, 4, GL_DEPTH_COMPONENT24, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, s.msaa_depth);
  ETHEAD_CHECK(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE,
               "MeshRenderer: multisampled framebuffer incomplete");
  glGenFramebuffers(1, &s.fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, s.fbo);
  glGenRenderbuffers(1, &s.colour);
  glBindRenderbuffer(GL_RENDERBUFFER, s.colour);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, s.colour);
  ETHEAD_CHECK(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE,
               "MeshRenderer: framebuffer incomplete");

  s.program = Link(kVertexShader, kFragmentShader);
  s.depth_program = Link(kDepthVertexShader, kDepthFragmentShader);
  glGenVertexArrays(1, &s.vao);
  glBindVertexArray(s.vao);
  glGenBuffers(3, s.vbo);
  glGenBuffers(1, &s.ebo);
  for (GLuint i = 0; i < 3; ++i) {
    glBindBuffer(GL_ARRAY_BUFFER, s.vbo[i]);
    glVertexAttribPointer(i, i < 2 ? 3 : 1, GL_FLOAT, GL_FALSE, 0, nullptr);
    glEnableVertexAttribArray(i);
  }
  ETHEAD_CHECK(glGetError() == GL_NO_ERROR, "MeshRenderer: OpenGL setup failed");
}

MeshRenderer::~MeshRenderer() {
  Impl& s = *impl_;
  if (s.context != EGL_NO_CONTEXT &&
      eglMakeCurrent(s.display, EGL_NO_SURFACE, EGL_NO_SURFACE, s.context)) {
    glDeleteBuffers(3, s.vbo);
    glDeleteBuffers(1, &s.ebo);
    glDeleteVertexArrays(1, &s.vao);
    glDeleteProgram(s.program);
    glDeleteProgram(s.depth_program);
    GLuint rbs[] = {s.msaa_colour, s.msaa_depth, s.colour, s.ao_colour, s.ao_depth};
    glDeleteRenderbuffers(5, rbs);
    GLuint fbs[] = {s.msaa_fbo, s.fbo, s.ao_fbo};
    glDeleteFramebuffers(3, fbs);
    eglMakeCurrent(s.display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(s.display, s.context);
  }
  // The display stays initialised: EGL displays are shared per process and
  // other renderers may still use it.
}

int MeshRenderer::width() const { return impl_->width; }
int MeshRenderer::height() const { return impl_->height; }

std::string MeshRenderer::Description() const {
  impl_->MakeCurrent();
  return StrCat(reinterpret_cast<const char*>(glGetString(GL_RENDERER)), ", OpenGL ",
                reinterpret_cast<const char*>(glGetString(GL_VERSION)));
}

at::Tensor MeshRenderer::Render(const at::Tensor& vertices, const at::Tensor& faces,
                                const Camera& camera, const at::Tensor& ambient) {
  ETHEAD_CHECK(vertices.dim() == 2 && vertices.size(1) == 3,
               "MeshRenderer::Render: vertices must be (V, 3), got ", vertices.sizes());
  ETHEAD_CHECK(faces.dim() == 2 && faces.size(1) == 3,
               "MeshRenderer::Render: faces must be (F, 3), got ", faces.sizes());
  Impl& s = *impl_;
  s.MakeCurrent();
  at::Tensor v = vertices.to(at::kCPU, at::kFloat).contiguous();
  at::Tensor n = VertexNormals(v, faces.to(at::kCPU)).contiguous();
  at::Tensor f = faces.to(at::kCPU, at::kInt).contiguous();
  ETHEAD_CHECK(f.numel() == 0 || (f.min().item<int>() >= 0 && f.max().item<int>() < v.size(0)),
               "MeshRenderer::Render: face indices outside [0, ", v.size(0), ")");
  at::Tensor amb = ambient.defined() ? ambient.to(at::kCPU, at::kFloat).contiguous()
                                     : at::ones({v.size(0)}, at::kFloat);
  ETHEAD_CHECK(amb.dim() == 1 && amb.size(0) == v.size(0),
               "MeshRenderer::Render: ambient must be (V,) = (", v.size(0), "), got ", amb.sizes());

  glBindFramebuffer(GL_FRAMEBUFFER, s.msaa_fbo);
  glViewport(0, 0, s.width, s.height);
  glClearColor(s.style.background[0], s.style.background[1], s.style.background[2], 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_MULTISAMPLE);
  glUseProgram(s.program);
  const Mat4 view = LookAt(camera);
  const Mat4 proj = Perspective(camera, static_cast<float>(s.width) / s.height);
  glUniformMatrix4fv(glGetUniformLocation(s.program, "u_view"), 1, GL_FALSE, view.data());
  glUniformMatrix4fv(glGetUniformLocation(s.program, "u_proj"), 1, GL_FALSE, proj.data());
  glUniform3fv(glGetUniformLocation(s.program, "u_colour"), 1, s.style.colour.data());
  glUniform3f(glGetUniformLocation(s.program, "u_cue"), camera.cue_start,
              std::max(camera.cue_range, 1e-6f), camera.cue_min);
  glBindVertexArray(s.vao);
  glBindBuffer(GL_ARRAY_BUFFER, s.vbo[0]);
  glBufferData(GL_ARRAY_BUFFER, v.numel() * sizeof(float), v.data_ptr<float>(), GL_STREAM_DRAW);
  glBindBuffer(GL_ARRAY_BUFFER, s.vbo[1]);
  glBufferData(GL_ARRAY_BUFFER, n.numel() * sizeof(float), n.data_ptr<float>(), GL_STREAM_DRAW);
  glBindBuffer(GL_ARRAY_BUFFER, s.vbo[2]);
  glBufferData(GL_ARRAY_BUFFER, amb.numel() * sizeof(float), amb.data_ptr<float>(), GL_STREAM_DRAW);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, s.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, f.numel() * sizeof(int32_t), f.data_ptr<int32_t>(),
               GL_STREAM_DRAW);
  glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(f.numel()), GL_UNSIGNED_INT, nullptr);

  glBindFramebuffer(GL_READ_FRAMEBUFFER, s.msaa_fbo);
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, s.fbo);
  glBlitFramebuffer(0, 0, s.width, s.height, 0, 0, s.width, s.height, GL_COLOR_BUFFER_BIT,
                    GL_NEAREST);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, s.fbo);
  at::Tensor rgba = at::empty({s.height, s.width, 4}, at::kByte);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, s.width, s.height, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data_ptr<uint8_t>());
  const GLenum err = glGetError();
  ETHEAD_CHECK(err == GL_NO_ERROR, "MeshRenderer::Render: OpenGL error 0x", std::hex, err);
  // OpenGL's first row is the bottom one.
  return rgba.flip({0}).slice(2, 0, 3).contiguous();
}

at::Tensor MeshRenderer::AmbientOcclusion(const at::Tensor& vertices, const at::Tensor& faces,
                                          int directions, int resolution) {
  ETHEAD_CHECK(
      vertices.dim() == 2 && vertices.size(1) == 3 && faces.dim() == 2 && faces.size(1) == 3,
      "MeshRenderer::AmbientOcclusion: expected vertices (V, 3) and faces (F, 3)");
  ETHEAD_CHECK(directions > 0 && resolution >= 16 && resolution <= 4096,
               "MeshRenderer::AmbientOcclusion: bad directions/resolution");
  Impl& s = *impl_;
  s.MakeCurrent();
  if (s.ao_resolution != resolution) {
    if (s.ao_fbo == 0) {
      glGenFramebuffers(1, &s.ao_fbo);
      glGenRenderbuffers(1, &s.ao_colour);
      glGenRenderbuffers(1, &s.ao_depth);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, s.ao_fbo);
    glBindRenderbuffer(GL_RENDERBUFFER, s.ao_colour);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, resolution, resolution);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, s.ao_colour);
    glBindRenderbuffer(GL_RENDERBUFFER, s.ao_depth);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, resolution, resolution);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, s.ao_depth);
    ETHEAD_CHECK(glCheckFramebufferStatus(GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE,
                 "MeshRenderer: occlusion framebuffer incomplete");
    s.ao_resolution = resolution;
  }
  at::Tensor v = vertices.to(at::kCPU, at::kFloat).contiguous();
  at::Tensor f = faces.to(at::kCPU, at::kInt).contiguous();
  at::Tensor n = VertexNormals(v, faces.to(at::kCPU));
  at::Tensor lo = std::get<0>(v.min(0)), hi = std::get<0>(v.max(0));
  at::Tensor centre = (lo + hi) * 0.5;
  const float radius = ((hi - lo) * 0.5).norm().item<float>() * 1.01f;
  // Depth tolerance: a few depth-map texels, so a surface does not shadow itself.
  const float bias = 3.0f * 2.0f * radius / resolution;

  glBindFramebuffer(GL_FRAMEBUFFER, s.ao_fbo);
  glViewport(0, 0, resolution, resolution);
  glEnable(GL_DEPTH_TEST);
  glDisable(GL_CULL_FACE);
  glUseProgram(s.depth_program);
  glBindVertexArray(s.vao);
  glBindBuffer(GL_ARRAY_BUFFER, s.vbo[0]);
  glBufferData(GL_ARRAY_BUFFER, v.numel() * sizeof(float), v.data_ptr<float>(), GL_STREAM_DRAW);
  glDisableVertexAttribArray(1);
  glDisableVertexAttribArray(2);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, s.ebo);
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, f.numel() * sizeof(int32_t), f.data_ptr<int32_t>(),
               GL_STREAM_DRAW);
  at::Tensor seen = at::zeros({v.size(0)}, at::kFloat), total = at::zeros({v.size(0)}, at::kFloat);
  at::Tensor depth = at::empty({resolution, resolution}, at::kFloat);
  const float golden = 3.14159265f * (3.0f - std::sqrt(5.0f));
  for (int k = 0; k < directions; ++k) {
    // Fibonacci sphere: evenly spread viewing directions.
    const float z = 1.0f - 2.0f * (k + 0.5f) / directions, rr = std::sqrt(1.0f - z * z);
    const Vec3 d = {rr * std::cos(golden * k), rr * std::sin(golden * k), z};
    Camera cam;
    cam.target = {centre[0].item<float>(), centre[1].item<float>(), centre[2].item<float>()};
    cam.eye = {cam.target[0] + 2 * radius * d[0], cam.target[1] + 2 * radius * d[1],
               cam.target[2] + 2 * radius * d[2]};
    cam.up = std::abs(d[1]) > 0.9f ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    const Mat4 view = LookAt(cam);
    // Orthographic box of the bounding sphere, depth 0 at the eye side.
    const float n0 = radius, f0 = 3 * radius;
    const Mat4 ortho = {1 / radius,
                        0,
                        0,
                        0,
                        0,
                        1 / radius,
                        0,
                        0,
                        0,
                        0,
                        -2 / (f0 - n0),
                        0,
                        0,
                        0,
                        -(f0 + n0) / (f0 - n0),
                        1};
    const Mat4 mvp = MatMul(ortho, view);
    glUniformMatrix4fv(glGetUniformLocation(s.depth_program, "u_mvp"), 1, GL_FALSE, mvp.data());
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(f.numel()), GL_UNSIGNED_INT, nullptr);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, resolution, resolution, GL_DEPTH_COMPONENT, GL_FLOAT,
                 depth.data_ptr<float>());
    // Each vertex in the same projection: visible if not behind the depth map.
    at::Tensor mt = at::from_blob(const_cast<float*>(mvp.data()), {4, 4}, at::kFloat).t();
    at::Tensor clip = at::matmul(at::cat({v, at::ones({v.size(0), 1})}, 1), mt.t());
    at::Tensor px = ((clip.select(1, 0) + 1) * 0.5 * resolution).floor().clamp(0, resolution - 1);
    at::Tensor py = ((clip.select(1, 1) + 1) * 0.5 * resolution).floor().clamp(0, resolution - 1);
    at::Tensor vd = (clip.select(1, 2) + 1) * 0.5;  // window depth in [0, 1]
    at::Tensor map = depth.reshape({-1}).index_select(0, (py * resolution + px).to(at::kLong));
    at::Tensor visible = (vd <= map + bias / (f0 - n0)).to(at::kFloat);
    at::Tensor facing = at::matmul(n, at::tensor({d[0], d[1], d[2]}, at::kFloat)).clamp_min(0);
    seen += visible * facing;
    total += facing;
  }
  glEnableVertexAttribArray(1);
  glEnableVertexAttribArray(2);
  const GLenum err = glGetError();
  ETHEAD_CHECK(err == GL_NO_ERROR, "MeshRenderer::AmbientOcclusion: OpenGL error 0x", std::hex,
               err);
  return (seen / total.clamp_min(1e-6)).clamp(0, 1);
}

}  // namespace ethead::render
