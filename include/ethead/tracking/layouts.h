// The folder layouts of the paper's datasets, and the import of a whole
// tree of tracker outputs into training clips (tracking/tracker_import.h does one
// clip). The tracker outputs mirror the videos' tree, one .npz per video:
//
//   ravdess  Actor_XX/MM-VV-EE-II-SS-RR-AA.npz   -> MM-VV-EE-II-SS-RR-AA
//   mead     <subject>/video/<view>/<emotion>/level_<k>/<nnn>.npz
//                                               -> <subject>_<view>_<emotion>_level_<k>_<nnn>
//   hdtf     <prefix>_<name>_<nnn>.npz (prefix RD, WDA or WRA)  -> the same stem
//   flat     any tree of .npz                  -> the path below the root, '/' -> '_'
//
// Output names parse under data/protocols.h (ParseRavdessName, ParseMeadName).
// The audio of a clip is the first that exists of: an audio file beside the
// tracker file (same stem), then in the media tree (--video): the video of
// the same relative path (its audio track), RAVDESS's audio-only release
// (03-VV-...) or audio-video release (01-VV-...) of the same recording
// anywhere below it, MEAD's <subject>/audio/<emotion>/level_<k>/<nnn>.m4a.
#ifndef ETHEAD_TRACKING_LAYOUTS_H_
#define ETHEAD_TRACKING_LAYOUTS_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"
#include "ethead/tracking/tracker_import.h"

namespace ethead::tracking {

enum class DatasetLayout { kRavdess, kMead, kHdtf, kFlat };
// "ravdess" / "mead" / "hdtf" / "flat"; throws naming the bad value.
DatasetLayout ParseDatasetLayout(const std::string& name);
const char* DatasetLayoutName(DatasetLayout layout);

// One tracker file to import.
struct ImportItem {
  std::string tracker;                  // the tracker .npz
  std::string name;                     // the output clip name
  std::vector<std::string> audio_from;  // candidate audio sources, in order of preference
};

struct LayoutScan {
  std::vector<ImportItem> items;                             // sorted by name
  std::vector<std::pair<std::string, std::string>> skipped;  // (file, why)
};

// Lists the tracker files below `input` in `layout` (`media`: the videos or
// audio tree, may be empty). Files whose path does not parse in the layout,
// other MEAD views than config.mead_view and RAVDESS songs are skipped with
// the reason; two files giving one output name is an error.
LayoutScan ScanLayout(DatasetLayout layout, const std::string& input, const std::string& media,
                      const ImportConfig& config);

struct DatasetImportOptions {
  TrackerFormat format = TrackerFormat::kSmirk;
  DatasetLayout layout = DatasetLayout::kFlat;
  std::string input, media, output;
  double video_fps = 0;  // > 0: overrides the files' fps
  bool strict = false;   // the first bad file is an error (nothing is written)
  ImportConfig config;
};

struct DatasetImportSummary {
  int64_t clips = 0;                                         // written
  int64_t sources = 0;                                       // tracker files imported
  std::vector<std::pair<std::string, std::string>> skipped;  // (file, why)
  double seconds = 0;                                        // audio written
};

// Imports a tree: every clip as <output>/<name>.npz + <name>.wav, and
// <output>/import.json (the options, config, per-file reports, the skips).
// The folder is built beside <output> and moved into place when complete;
// an existing <output> is replaced only if it is empty or an earlier import
// (it holds import.json), else an error. Throws when nothing was imported.
DatasetImportSummary ImportDataset(const DatasetImportOptions& options);

}  // namespace ethead::tracking

#endif  // ETHEAD_TRACKING_LAYOUTS_H_
