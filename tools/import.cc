// ethead import: face-tracker outputs of a video dataset -> training clips
// (tracking/layouts.h, tracking/tracker_import.h; docs/real-data.md).
#include <cstdio>
#include <string>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#include "ethead/tracking/layouts.h"

namespace ethead::tools {

int ImportMain(int argc, char** argv) {
  std::string from, layout;
  tracking::DatasetImportOptions o;
  bool strict = false;
  ArgParser args("ethead import",
                 "import --from smirk|emoca|flame --layout ravdess|mead|hdtf|flat --input "
                 "<tracker outputs> [--video <videos or audio tree>] --output <clips> "
                 "[--video-fps N] [--strict] [--set key=value ...]",
                 "Converts a face tracker's per-video fits into training clips (<clip>.npz at "
                 "25 fps + <clip>.wav, 16 kHz mono) named so that `ethead split` and the "
                 "protocols parse them: the global rotation becomes the neck, shape is the "
                 "clip's median, lost frames and jumps are interpolated or split the clip, "
                 "30 -> 25 fps by slerp and interpolation, Savitzky-Golay smoothing "
                 "(docs/real-data.md). Unlike `ethead prep 3d`, which caches the speech "
                 "features of clips that already exist, this makes the clips. Files that "
                 "do not parse or convert are skipped and listed (--strict: the first is an "
                 "error); the output folder appears complete or not at all.");
  ConfigArgs<tracking::ImportConfig> cfg(args, "conversion config JSON (the keys --set takes)");
  args.AddString("from", &from, "tracker format: smirk, emoca or flame", true);
  args.AddString("layout", &layout, "input layout: ravdess, mead, hdtf or flat", true);
  args.AddString("input", &o.input, "folder of tracker .npz files (mirroring the videos)", true);
  args.AddString("video", &o.media,
                 "videos or audio tree: the audio source when none lies beside a tracker file");
  args.AddString("output", &o.output, "clips folder to write", true);
  args.AddDouble("video-fps", &o.video_fps, "the videos' frame rate (overrides the files' fps)");
  args.AddFlag("strict", &strict, "stop at the first file that cannot be imported");
  cfg.Option("long-gap", "long_gap", "split or drop a clip at a long tracking gap");
  cfg.Option("mead-view", "mead_view", "MEAD camera view to import");
  args.SetEpilog(
      "examples:\n"
      "  ethead import --from smirk --layout ravdess --input smirk/ravdess --video RAVDESS \\\n"
      "      --output clips/ravdess\n"
      "  ethead import --from smirk --layout mead --input smirk/mead --video MEAD \\\n"
      "      --output clips/mead --video-fps 30 --set neck_relative_to_median=true\n"
      "  ethead import --from emoca --layout hdtf --input emoca/hdtf --video HDTF/videos \\\n"
      "      --output clips/hdtf --set long_gap=drop\n");
  if (!args.Parse(argc, argv)) return 0;
  o.format = tracking::ParseTrackerFormat(from);
  o.layout = tracking::ParseDatasetLayout(layout);
  ETHEAD_CHECK(o.video_fps >= 0, "--video-fps: expected a frame rate > 0, got ", o.video_fps);
  o.strict = strict;
  o.config = cfg.Resolve();
  const tracking::DatasetImportSummary s = tracking::ImportDataset(o);
  for (const auto& [file, why] : s.skipped)
    std::printf("skipped %s: %s\n", file.c_str(), why.c_str());
  std::printf(
      "imported %lld of %lld tracker file(s): %lld clip(s), %.1f s of audio, in '%s' "
      "(report: import.json); %lld skipped\n",
      static_cast<long long>(s.sources),
      static_cast<long long>(s.sources + static_cast<int64_t>(s.skipped.size())),
      static_cast<long long>(s.clips), s.seconds, o.output.c_str(),
      static_cast<long long>(s.skipped.size()));
  return 0;
}

}  // namespace ethead::tools
