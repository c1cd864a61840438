// The page `ethead view` writes (docs/viewer.md): one self-contained HTML file
// that plays a FLAME animation with its audio on three.js, with the .glb, the
// WAV and three.js embedded (base64), so it needs no network and no server.
#ifndef ETHEAD_FLAME_VIEWER_PAGE_H_
#define ETHEAD_FLAME_VIEWER_PAGE_H_

#include <string>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"

namespace ethead::flame {

struct ViewerPage {
  std::string glb;              // the animation's .glb bytes (GltfBytes, or a file's, CheckGlb'd)
  std::string wav;              // the audio's WAV bytes, or "" for none
  std::string source;           // the input's file name, shown on the page
  Json extra = Json::object();  // "box", "fps", "ambient" where known (the page's defaults else)
};

// Where a build placed three.js and the page template, in the order they are
// tried: $ETHEAD_WEB_DIR, the install tree (<prefix>/share/ethead/web beside
// the running <prefix>/bin/ethead), then `build_dir` (the build tree's) when
// not empty.
std::vector<std::string> WebDirCandidates(const std::string& build_dir);

// The first folder of `candidates` that holds three.js (three.core.js) and
// the template (viewer.html); throws listing every candidate and how to
// vendor three.js.
std::string FindWebDir(const std::vector<std::string>& candidates);

// The bytes of the WAV file a page plays; throws naming `path` when it is not
// a RIFF/WAVE file (browsers play WAV from the page).
std::string ReadPageAudio(const std::string& path);

// The page of a sequence: its .glb (GltfBytes; without the head rotation
// with `zero_pose`), box and fps; `source` names it on the page and in errors.
ViewerPage SequencePage(const FlameModel& model, const FlameSequence& seq, bool zero_pose,
                        const std::string& source);
// The page of an exported .glb file (checked with CheckGlb).
ViewerPage GlbPage(const std::string& path);

// The box {"min": [x, y, z], "max": [...]} of every frame's vertices (skinned
// 256 frames at a time; without the head rotation with `zero_pose`), as the
// preview video frames its camera.
Json SequenceBox(const FlameModel& model, const FlameSequence& seq, bool zero_pose);

// `web_dir`'s viewer.html with the page's data and three.js's modules
// embedded; "</" inside the data is escaped so that no string closes the
// script. Throws naming a marker the template lacks.
std::string AssembleViewerPage(const std::string& web_dir, const ViewerPage& page);

}  // namespace ethead::flame

#endif  // ETHEAD_FLAME_VIEWER_PAGE_H_
