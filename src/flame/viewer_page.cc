#include "ethead/flame/viewer_page.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "ethead/core/error.h"
#include "ethead/flame/gltf_export.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"

namespace ethead::flame {
namespace fs = std::filesystem;
namespace {

void Replace(std::string* page, const std::string& marker, const std::string& value) {
  const size_t at = page->find(marker);
  ETHEAD_CHECK(at != std::string::npos, "ethead view: the page template lacks ", marker);
  page->replace(at, marker.size(), value);
}

}  // namespace

std::vector<std::string> WebDirCandidates(const std::string& build_dir) {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("ETHEAD_WEB_DIR")) candidates.push_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back((exe.parent_path() / "../share/ethead/web").string());
  if (!build_dir.empty()) candidates.push_back(build_dir);
  return candidates;
}

std::string ReadPageAudio(const std::string& path) {
  io::CheckInputFile(path);
  std::string wav = io::ReadFile(path);
  ETHEAD_CHECK(wav.size() >= 44 && wav.compare(0, 4, "RIFF") == 0 && wav.compare(8, 4, "WAVE") == 0,
               "--audio '", path,
               "' is not a WAV file (RIFF/WAVE header); browsers play WAV from the page");
  return wav;
}

ViewerPage SequencePage(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                        const std::string& source) {
  ViewerPage page;
  page.source = fs::path(source).filename().string();
  page.glb = GltfBytes(model, seq, GltfFormat::kGlb, zero_pose, source);
  page.extra["box"] = SequenceBox(model, seq, zero_pose);
  page.extra["fps"] = seq.fps;
  return page;
}

ViewerPage GlbPage(const std::string& path) {
  ViewerPage page;
  page.source = fs::path(path).filename().string();
  page.glb = io::ReadFile(path);
  CheckGlb(page.glb, path);
  return page;
}

std::string FindWebDir(const std::vector<std::string>& candidates) {
  std::error_code ec;
  for (const std::string& c : candidates)
    if (fs::is_regular_file(fs::path(c) / "three.core.js", ec) &&
        fs::is_regular_file(fs::path(c) / "viewer.html", ec))
      return c;
  std::string tried;
  for (const std::string& c : candidates) tried += " " + c;
  ETHEAD_FAIL(
      "ethead view: three.js is not vendored (looked in:", tried,
      "); run scripts/setup.sh (it runs `npm ci` in tools/web) and configure the build again, "
      "or set ETHEAD_WEB_DIR");
}

Json SequenceBox(const FlameModel& model, const FlameSequence& seq, bool zero_pose) {
  c10::InferenceMode guard;
  at::Tensor lo, hi;
  for (int64_t t0 = 0; t0 < seq.frames(); t0 += 256) {
    const int64_t t1 = std::min(seq.frames(), t0 + 256);
    const at::Tensor v =
        SkinFrames(model, seq.exp.slice(0, t0, t1), seq.jaw.slice(0, t0, t1),
                   zero_pose ? at::Tensor() : seq.neck.slice(0, t0, t1), seq.shape, 256)
            .vertices.reshape({-1, 3})
            .to(at::kFloat);
    const at::Tensor l = std::get<0>(v.min(0)), h = std::get<0>(v.max(0));
    lo = lo.defined() ? at::minimum(lo, l) : l;
    hi = hi.defined() ? at::maximum(hi, h) : h;
  }
  return {{"min", {lo[0].item<float>(), lo[1].item<float>(), lo[2].item<float>()}},
          {"max", {hi[0].item<float>(), hi[1].item<float>(), hi[2].item<float>()}}};
}

std::string AssembleViewerPage(const std::string& web, const ViewerPage& p) {
  std::string page = io::ReadFile(web + "/viewer.html");
  Json data = p.extra;
  data["glb"] = Base64Encode(p.glb);
  data["audio"] = p.wav.empty() ? "" : Base64Encode(p.wav);
  data["source"] = p.source;
  std::string json = data.dump();
  // Inside <script>: no "</" may close it early ('<' occurs only in strings).
  for (size_t at = json.find("</"); at != std::string::npos; at = json.find("</", at + 3))
    json.replace(at, 2, "<\\/");
  Replace(&page, "@ETHEAD_DATA@", json);
  Replace(&page, "@ETHEAD_THREE_CORE@", Base64Encode(io::ReadFile(web + "/three.core.js")));
  Replace(&page, "@ETHEAD_THREE_MODULE@", Base64Encode(io::ReadFile(web + "/three.module.js")));
  Replace(&page, "@ETHEAD_BUFFER_GEOMETRY_UTILS@",
          Base64Encode(io::ReadFile(web + "/BufferGeometryUtils.js")));
  Replace(&page, "@ETHEAD_SKELETON_UTILS@", Base64Encode(io::ReadFile(web + "/SkeletonUtils.js")));
  Replace(&page, "@ETHEAD_GLTF_LOADER@", Base64Encode(io::ReadFile(web + "/GLTFLoader.js")));
  return page;
}

}  // namespace ethead::flame
