// ethead prep av: a folder of talking-head videos into the audio-visual
// pre-training cache (docs/mase-data.md).
#include <ATen/Parallel.h>

#include <cstdio>
#include <string>

#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#ifdef ETHEAD_WITH_VIDEO
#include "ethead/av/av_prep.h"
#endif

namespace ethead::tools {

int PrepAvMain(int argc, char** argv) {
  std::string input, output;
  ArgParser args("ethead prep av",
                 "prep av --input <folder of videos> --output <cache> [--face-size 112] "
                 "[--crop centre|detector] [--shard-clips N] [--speakers auto|none] "
                 "[--threads N] [--set key=value ...]",
                 "Decodes every video below --input (.mp4, .mkv, .avi, .mov, .webm, .m4v), "
                 "resamples it to 25 fps, crops the face (the centre square, or OpenCV's face "
                 "detector smoothed over time) and takes its sound from <stem>.wav beside it or "
                 "from the video (ffmpeg); computes log-Mel, F0 and the emotion saliency "
                 "(against each speaker's log-F0 baseline when the folder layout names "
                 "speakers, else each clip's own) and writes the sharded cache the pre-trainer "
                 "reads. Rerunning with the same --output resumes: finished shards are reused.");
  args.AddString("input", &input, "folder of videos (searched recursively)", true);
  args.AddString("output", &output, "cache folder (new, empty, or an earlier cache to resume)",
                 true);
#ifdef ETHEAD_WITH_VIDEO
  ConfigArgs<av::AvPrepConfig> cfg(args, "prep config JSON (the keys --set takes)");
  cfg.Option("face-size", "video.face_size", "face crop pixels (square)");
  cfg.Option("crop", "video.crop", "centre | detector (Haar cascade, package opencv-data)");
  cfg.Option("shard-clips", "shard_clips", "clips per shard");
  cfg.Option(
      "speakers", "speakers",
      "auto: per-speaker saliency baselines where the layout names speakers; none: per clip");
#endif
  args.SetEpilog(
      "examples:\n"
      "  ethead prep av --input data/synth/videos --output data/av-synth --face-size 32\n"
      "  ethead prep av --input CelebV-HQ/35666 --output data/av-celebv --crop detector "
      "--threads 16\n");
  if (!args.Parse(argc, argv)) return 0;
#ifndef ETHEAD_WITH_VIDEO
  ETHEAD_FAIL(
      "this build cannot read video: OpenCV (with videoio and objdetect) was not found at "
      "configure time (Debian: apt-get install libopencv-dev, then reconfigure)");
#else
  const av::AvPrepConfig config = cfg.Resolve();
  const av::AvPrepSummary s = av::WriteAvCache(input, output, config, at::get_num_threads());
  std::printf(
      "%s: %lld clip(s) in %lld shard(s) written, %lld reused; %lld skipped; %s baselines; "
      "%.1f s\n",
      output.c_str(), static_cast<long long>(s.clips), static_cast<long long>(s.shards_written),
      static_cast<long long>(s.shards_reused), static_cast<long long>(s.skipped),
      s.baseline.c_str(), s.elapsed_seconds);
#endif
  return 0;
}

}  // namespace ethead::tools
