// ethead view: a FLAME sequence (or an ethead .glb) -> one self-contained HTML
// page that plays the animation with its audio on three.js (docs/viewer.md).
#include <c10/core/InferenceMode.h>

#include <cstdio>
#include <filesystem>
#include <string>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/viewer_page.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#ifdef ETHEAD_WITH_RENDER
#include "ethead/render/preview.h"
#endif
#ifndef ETHEAD_WEB_BUILD_DIR
#define ETHEAD_WEB_BUILD_DIR ""
#endif

namespace ethead::tools {

int ViewMain(int argc, char** argv) {
  std::string input, flame_path, audio, output;
  bool zero_pose = false;
  ArgParser args("ethead view",
                 "ethead view <seq.npz | anim.glb> [--flame model.npz] [--audio clip.wav] "
                 "--output viewer.html [--zero-pose]",
                 "Writes one self-contained HTML page that plays a FLAME sequence with its "
                 "audio in a web browser: the animation as a .glb (ethead export --format glb), "
                 "the WAV and three.js are embedded, so the page needs no network and no "
                 "server. Controls: play/pause and a frame slider; ?frame=k shows frame k.");
  args.AddString("input", &input, "sequence .npz (needs --flame) or a .glb from ethead export",
                 true);
  args.SetPositional("input");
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
  const std::string page_ext = io::LowerExtension(output), ext = io::LowerExtension(input);
  ETHEAD_CHECK(page_ext == ".html" || page_ext == ".htm", "--output '", output,
               "' must end in .html");
  io::CheckInputFile(input);
  const bool is_glb = ext == ".glb";
  ETHEAD_CHECK(is_glb || ext == ".npz", "--input '", input,
               "' is neither a sequence .npz nor a .glb");
  ETHEAD_CHECK(is_glb || !flame_path.empty(), "--input '", input,
               "' is a sequence: --flame model.npz is needed to build its mesh");
  ETHEAD_CHECK(!is_glb || !zero_pose, "--zero-pose applies to a sequence input, not to a .glb");
  if (!flame_path.empty()) io::CheckInputFile(flame_path);
  const std::string wav = audio.empty() ? "" : flame::ReadPageAudio(audio);
  io::CheckNoAlias(output, {input, flame_path, audio});
  io::CheckOutputFile(output);
  const std::string web = flame::FindWebDir(flame::WebDirCandidates(ETHEAD_WEB_BUILD_DIR));

  flame::ViewerPage page;
  if (is_glb) {
    page = flame::GlbPage(input);
  } else {
    c10::InferenceMode guard;
    const flame::FlameModel model = flame::FlameModel::Load(flame_path);
    page = flame::SequencePage(model, flame::ReadFlameSequence(input), zero_pose, input);
#ifdef ETHEAD_WITH_RENDER
    // The preview's ambient occlusion of the template (closed mouth).
    const auto ambient = render::RoundedOcclusion(model.v_template(), model.faces());
    if (!ambient.empty()) page.extra["ambient"] = ambient;
#endif
  }
  page.wav = wav;
  const std::string html = flame::AssembleViewerPage(web, page);
  io::WriteFileAtomic(output, html);
  ETHEAD_CHECK(std::filesystem::file_size(output) == html.size(), output,
               ": written size does not match");
  std::printf("wrote %s (%zu bytes: %zu-byte .glb%s)\n", output.c_str(), html.size(),
              page.glb.size(), wav.empty() ? ", no audio" : ", with audio");
  return 0;
}

}  // namespace ethead::tools
