// ethead view: a FLAME sequence (or an ethead .glb) -> one self-contained HTML
// page that plays the animation with its audio on three.js (docs/viewer.md).
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/gltf_export.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#ifdef ETHEAD_WITH_RENDER
#include "ethead/render/mesh_renderer.h"
#endif

namespace ethead::tools {
namespace {

namespace fs = std::filesystem;

bool EndsWith(const std::string& s, const std::string& ext) {
  if (s.size() < ext.size()) return false;
  for (size_t i = 0; i < ext.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(s[s.size() - ext.size() + i])) != ext[i])
      return false;
  return true;
}

// Where the build placed three.js and the page template: $ETHEAD_WEB_DIR, the
// install tree (<prefix>/share/ethead/web beside <prefix>/bin/ethead) or the
// build tree.
std::string FindWebDir() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("ETHEAD_WEB_DIR")) candidates.push_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back((exe.parent_path() / "../share/ethead/web").string());
#ifdef ETHEAD_WEB_BUILD_DIR
  candidates.push_back(ETHEAD_WEB_BUILD_DIR);
#endif
  for (const std::string& c : candidates)
    if (fs::is_regular_file(fs::path(c) / "three.core.js", ec)) return c;
  std::string tried;
  for (const std::string& c : candidates) tried += " " + c;
  ETHEAD_FAIL(
      "ethead view: three.js is not vendored (looked in:", tried,
      "); run tools/setup.sh (it runs `npm ci` in tools/web) and configure the build again, "
      "or set ETHEAD_WEB_DIR");
}

void Replace(std::string* page, const std::string& marker, const std::string& value) {
  const size_t at = page->find(marker);
  ETHEAD_CHECK(at != std::string::npos, "ethead view: the page template lacks ", marker);
  page->replace(at, marker.size(), value);
}

}  // namespace

int ViewMain(int argc, char** argv) {
  std::string input, flame_path, audio, output, device = "cpu";
  bool zero_pose = false;
  // `ethead view seq.npz ...`: a first argument that is not an option is --input.
  std::vector<std::string> rewritten;
  std::vector<char*> av;
  if (argc >= 1 && argv[0][0] != '-') {
    rewritten = {"--input", argv[0]};
    for (int i = 1; i < argc; ++i) rewritten.push_back(argv[i]);
    for (std::string& s : rewritten) av.push_back(s.data());
    argc = static_cast<int>(av.size());
    argv = av.data();
  }
  ArgParser args("ethead view",
                 "ethead view <seq.npz | anim.glb> [--flame model.npz] [--audio clip.wav] "
                 "--output viewer.html [--zero-pose]",
                 "Writes one self-contained HTML page that plays a FLAME sequence with its "
                 "audio in a web browser: the animation as a .glb (ethead export --format glb), "
                 "the WAV and three.js are embedded, so the page needs no network and no "
                 "server. Controls: play/pause and a frame slider; ?frame=k shows frame k.");
  args.AddString("input", &input, "sequence .npz (needs --flame) or a .glb from ethead export",
                 true);
  args.AddString("flame", &flame_path, "FLAME model .npz (for a sequence input)");
  args.AddString("audio", &audio, "WAV file to play with the animation");
  args.AddString("output", &output, "the page (.html)", true);
  args.AddFlag("zero-pose", &zero_pose, "zero the head rotation (neck), keep the jaw");
  args.SetEpilog(
      "examples:\n"
      "  ethead view clip.npz --flame model.npz --audio clip.wav --output clip.html\n"
      "  ethead view clip.glb --audio clip.wav --output clip.html\n");
  if (!args.Parse(argc, argv)) return 0;

  // Every argument checked before any work.
  ETHEAD_CHECK(EndsWith(output, ".html") || EndsWith(output, ".htm"), "--output '", output,
               "' must end in .html");
  io::CheckInputFile(input);
  const bool is_glb = EndsWith(input, ".glb");
  ETHEAD_CHECK(is_glb || EndsWith(input, ".npz"), "--input '", input,
               "' is neither a sequence .npz nor a .glb");
  ETHEAD_CHECK(is_glb || !flame_path.empty(), "--input '", input,
               "' is a sequence: --flame model.npz is needed to build its mesh");
  ETHEAD_CHECK(!is_glb || !zero_pose, "--zero-pose applies to a sequence input, not to a .glb");
  if (!flame_path.empty()) io::CheckInputFile(flame_path);
  std::string wav;
  if (!audio.empty()) {
    io::CheckInputFile(audio);
    wav = io::ReadFile(audio);
    ETHEAD_CHECK(
        wav.size() >= 44 && wav.compare(0, 4, "RIFF") == 0 && wav.compare(8, 4, "WAVE") == 0,
        "--audio '", audio,
        "' is not a WAV file (RIFF/WAVE header); browsers play WAV "
        "from the page");
  }
  io::CheckNoAlias(output, {input, flame_path, audio});
  io::CheckOutputFile(output);
  const std::string web = FindWebDir();
  std::string page = io::ReadFile(web + "/viewer.html");

  nlohmann::json data;
  std::string glb;
  if (is_glb) {
    glb = io::ReadFile(input);
    flame::CheckGlb(glb, input);
  } else {
    c10::InferenceMode guard;
    const flame::FlameSequence seq = flame::ReadFlameSequence(input);
    const flame::FlameModel model = flame::FlameModel::Load(flame_path);
    glb = flame::GltfBytes(model, seq, flame::GltfFormat::kGlb, zero_pose, input);
    // The box of every frame's vertices, as the preview video frames its camera.
    at::Tensor lo, hi;
    for (int64_t t0 = 0; t0 < seq.frames(); t0 += 256) {
      const int64_t t1 = std::min(seq.frames(), t0 + 256);
      const at::Tensor v =
          flame::SkinFrames(model, seq.exp.slice(0, t0, t1), seq.jaw.slice(0, t0, t1),
                            zero_pose ? at::Tensor() : seq.neck.slice(0, t0, t1), seq.shape, 256)
              .vertices.reshape({-1, 3})
              .to(at::kFloat);
      const at::Tensor l = std::get<0>(v.min(0)), h = std::get<0>(v.max(0));
      lo = lo.defined() ? at::minimum(lo, l) : l;
      hi = hi.defined() ? at::maximum(hi, h) : h;
    }
    data["box"] = {{"min", {lo[0].item<float>(), lo[1].item<float>(), lo[2].item<float>()}},
                   {"max", {hi[0].item<float>(), hi[1].item<float>(), hi[2].item<float>()}}};
    data["fps"] = seq.fps;
#ifdef ETHEAD_WITH_RENDER
    // The preview's ambient occlusion of the template (closed mouth).
    try {
      render::MeshRenderer renderer(16, 16);
      const at::Tensor ao =
          renderer.AmbientOcclusion(model.v_template(), model.faces()).to(at::kFloat).contiguous();
      std::vector<float> values(ao.data_ptr<float>(), ao.data_ptr<float>() + ao.numel());
      for (float& x : values) x = std::round(x * 1000.0f) / 1000.0f;
      data["ambient"] = values;
    } catch (const Error& e) {
      spdlog::warn("no ambient occlusion in the page (the preview's OpenGL is unavailable: {})",
                   e.what());
    }
#endif
  }
  data["glb"] = flame::Base64Encode(glb);
  data["audio"] = wav.empty() ? "" : flame::Base64Encode(wav);
  data["source"] = fs::path(input).filename().string();
  std::string json = data.dump();
  // Inside <script>: no "</" may close it early ('<' occurs only in strings).
  for (size_t at = json.find("</"); at != std::string::npos; at = json.find("</", at + 3))
    json.replace(at, 2, "<\\/");
  Replace(&page, "@ETHEAD_DATA@", json);
  Replace(&page, "@ETHEAD_THREE_CORE@", flame::Base64Encode(io::ReadFile(web + "/three.core.js")));
  Replace(&page, "@ETHEAD_THREE_MODULE@",
          flame::Base64Encode(io::ReadFile(web + "/three.module.js")));
  Replace(&page, "@ETHEAD_BUFFER_GEOMETRY_UTILS@",
          flame::Base64Encode(io::ReadFile(web + "/BufferGeometryUtils.js")));
  Replace(&page, "@ETHEAD_SKELETON_UTILS@",
          flame::Base64Encode(io::ReadFile(web + "/SkeletonUtils.js")));
  Replace(&page, "@ETHEAD_GLTF_LOADER@", flame::Base64Encode(io::ReadFile(web + "/GLTFLoader.js")));
  io::WriteFileAtomic(output, page);
  ETHEAD_CHECK(fs::file_size(output) == page.size(), output, ": written size does not match");
  std::printf("wrote %s (%zu bytes: %zu-byte .glb%s)\n", output.c_str(), page.size(), glb.size(),
              wav.empty() ? ", no audio" : ", with audio");
  return 0;
}

}  // namespace ethead::tools
