// ethead view: a FLAME sequence (or an ethead .glb) -> one self-contained HTML
// page that plays the animation with its audio on three.js (docs/viewer.md).
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/gltf_export.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/viewer_page.h"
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
std::vector<std::string> WebDirCandidates() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("ETHEAD_WEB_DIR")) candidates.push_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back((exe.parent_path() / "../share/ethead/web").string());
#ifdef ETHEAD_WEB_BUILD_DIR
  candidates.push_back(ETHEAD_WEB_BUILD_DIR);
#endif
  return candidates;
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
  const std::string web = flame::FindWebDir(WebDirCandidates());

  flame::ViewerPage page;
  page.wav = wav;
  page.source = fs::path(input).filename().string();
  if (is_glb) {
    page.glb = io::ReadFile(input);
    flame::CheckGlb(page.glb, input);
  } else {
    c10::InferenceMode guard;
    const flame::FlameSequence seq = flame::ReadFlameSequence(input);
    const flame::FlameModel model = flame::FlameModel::Load(flame_path);
    page.glb = flame::GltfBytes(model, seq, flame::GltfFormat::kGlb, zero_pose, input);
    page.extra["box"] = flame::SequenceBox(model, seq, zero_pose);
    page.extra["fps"] = seq.fps;
#ifdef ETHEAD_WITH_RENDER
    // The preview's ambient occlusion of the template (closed mouth).
    try {
      render::MeshRenderer renderer(16, 16);
      const at::Tensor ao =
          renderer.AmbientOcclusion(model.v_template(), model.faces()).to(at::kFloat).contiguous();
      std::vector<float> values(ao.data_ptr<float>(), ao.data_ptr<float>() + ao.numel());
      for (float& x : values) x = std::round(x * 1000.0f) / 1000.0f;
      page.extra["ambient"] = values;
    } catch (const Error& e) {
      spdlog::warn("no ambient occlusion in the page (the preview's OpenGL is unavailable: {})",
                   e.what());
    }
#endif
  }
  const std::string html = flame::AssembleViewerPage(web, page);
  io::WriteFileAtomic(output, html);
  ETHEAD_CHECK(fs::file_size(output) == html.size(), output, ": written size does not match");
  std::printf("wrote %s (%zu bytes: %zu-byte .glb%s)\n", output.c_str(), html.size(),
              page.glb.size(), wav.empty() ? ", no audio" : ", with audio");
  return 0;
}

}  // namespace ethead::tools
