// ethead stream: speech on standard input -> FLAME frames on standard output as
// they are generated, window by window (pipeline::SpeechStream, served by
// pipeline::RunSession).
#include <unistd.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/audio/decode.h"
#include "ethead/audio/media.h"
#include "ethead/core/error.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/pipeline/stream_session.h"
#include "inference_flags.h"

namespace ethead::tools {

int StreamMain(int argc, char** argv) {
  std::string checkpoint, input = "-", format = "jsonl", report, shape_file;
  double rate = 0, chunk_ms = 20;
  bool realtime = false, quiet = false;
  ArgParser args(
      "ethead stream",
      "stream --checkpoint <run> [--input -|file] [--rate 16000] [--format jsonl|npy] "
      "[--sampler ddpm|ddim] [--steps N] [--seed S] [--device D] [--chunk-ms MS] [options]",
      "Reads speech while it arrives and writes FLAME frames to standard output as soon as "
      "each 32-frame window (1.28 s) is generated: raw 16-bit little-endian mono PCM from "
      "standard input (--input -, the default; at --rate Hz, resampled to 16 kHz), or an "
      "audio file (decoded, resampled, and fed in --chunk-ms chunks; --realtime paces them "
      "as the audio plays). --format jsonl: one line per frame {\"frame\", \"time\", \"exp\" "
      "[50], \"jaw\" [3], \"neck\" [3]} (axis-angle, radians); npy: one complete .npy array "
      "(k, 56) float32 per window (exp 50, jaw 3, neck 3), back to back (numpy.load reads "
      "them one after the other from the stream). Output is flushed per window. Standard "
      "error gets each window's latency (audio received -> frames written) and a summary; "
      "--report writes them as JSON. The subject's shape comes from --shape, or for a file "
      "from a <name>.npz beside it, as `ethead infer` takes it; else the mean head. The same "
      "seed and sampler give the frames of `ethead infer` where the features allow "
      "(docs/streaming.md).");
  args.AddString("checkpoint", &checkpoint, "run folder or checkpoint folder", true);
  args.AddString("input", &input,
                 "- (raw PCM on standard input, the default) or a speech file (audio or video)");
  args.AddDouble("rate", &rate, "sample rate of raw PCM in Hz (default 16000; others resampled)");
  args.AddString("format", &format, "jsonl (default) | npy");
  args.AddDouble("chunk-ms", &chunk_ms,
                 "samples read at a time, in ms of audio (default 20; files and raw PCM)");
  args.AddFlag("realtime", &realtime, "feed a file's chunks at the pace of its audio");
  args.AddString("shape", &shape_file, "a sequence .npz whose `shape` (100) is the subject's");
  args.AddString("report", &report, "also write the latencies and settings as JSON");
  args.AddFlag("summary-only", &quiet, "no per-window lines on standard error, the summary only");
  ConfigArgs<pipeline::InferenceOptions> cfg(args);
  AddSamplerFlags(cfg, "the seed of `ethead infer`'s first utterance");
  AddStreamFlags(cfg);
  args.SetEpilog(
      "examples:\n"
      "  arecord -f S16_LE -r 16000 -c 1 | ethead stream --checkpoint runs/tiny > frames.jsonl\n"
      "  sox speech.wav -t raw -e signed -b 16 -c 1 -r 16000 - | \\\n"
      "      ethead stream --checkpoint runs/paper --sampler ddim --steps 25 --device cuda\n"
      "  ethead stream --checkpoint runs/tiny --input speech.wav --realtime --report lat.json\n");
  if (!args.Parse(argc, argv)) return 0;
  const pipeline::InferenceOptions o = cfg.Resolve();
  // Every argument checked before the model loads or a byte is read.
  ETHEAD_CHECK(format == "jsonl" || format == "npy", "--format: jsonl or npy, got '", format, "'");
  ETHEAD_CHECK(std::isfinite(chunk_ms) && chunk_ms >= 1.0 / 16 && chunk_ms <= 60000, "--chunk-ms ",
               chunk_ms, " is outside [0.0625, 60000] ms");
  const bool raw = input == "-";
  ETHEAD_CHECK(raw || rate == 0, "--rate ", rate,
               ": a file's header gives its rate; --rate is for raw PCM on standard input");
  ETHEAD_CHECK(!realtime || !raw, "--realtime paces a file; raw PCM arrives at its own pace");
  if (rate == 0) rate = audio::kSpeechRate;
  ETHEAD_CHECK(std::isfinite(rate) && rate >= 1000 && rate <= 768000, "--rate ", rate,
               " Hz is outside [1000, 768000] Hz");
  if (!report.empty()) {
    io::CheckOutputFile(report);
    io::CheckNoAlias(report, {checkpoint, input, shape_file});
  }
  ETHEAD_CHECK(isatty(1) == 0 || format == "jsonl",
               "--format npy: standard output is a terminal; redirect it to a file or a pipe");
  // A reader that goes away is reported as an error, not a silent kill.
  std::signal(SIGPIPE, SIG_IGN);

  // A file is decoded (and so checked) before the model loads; reading and
  // pacing start once the stream is ready, so load time is no window's latency.
  std::vector<float> file_samples;
  if (!raw)
    file_samples = WithContext("'" + input + "'",
                               [&] { return audio::LoadSpeechFile(input, audio::kSpeechRate); });
  const at::Tensor shape = !shape_file.empty() ? pipeline::ReadShape(shape_file)
                           : raw               ? at::Tensor()
                                               : pipeline::ShapeBesideAudio(input);
  pipeline::TalkingHead head(checkpoint, o);
  const std::unique_ptr<pipeline::SpeechStream> stream = head.OpenStream(shape);
  const std::shared_ptr<pipeline::ChunkSource> source =
      raw ? pipeline::ChunkSource::Pcm(0, rate,
                                       std::max<int64_t>(1, std::llround(chunk_ms * rate / 1000.0)))
          : pipeline::ChunkSource::Samples(std::move(file_samples), audio::kSpeechRate,
                                           std::max<int64_t>(1, std::llround(chunk_ms * 16.0)),
                                           realtime);
  pipeline::SessionOptions so;
  so.format = format;
  if (!quiet)
    so.on_window = [](const Json& w) { std::fputs(pipeline::WindowLine(w).c_str(), stderr); };
  const pipeline::SessionResult r = pipeline::RunSession(
      *stream, *source,
      [](const std::string& bytes, int64_t before) { pipeline::WriteAll(1, bytes, before); }, so);
  const Json& s = r.summary;
  std::fputs(pipeline::SummaryLine(s, stream->window(), o.stream.lookahead_ms).c_str(), stderr);
  if (!report.empty()) {
    const Json settings = {
        {"input", input}, {"chunk_ms", chunk_ms}, {"realtime", realtime}, {"format", format}};
    io::WriteFileAtomic(report, pipeline::SessionReport(head, r, settings).dump(2) + "\n");
  }
  return 0;
}

}  // namespace ethead::tools
