// Speed of the audio front end on one thread: decoding + resampling, Mel, F0
// and the whole feature set for 10 minutes of speech, with torchaudio's
// MelSpectrogram timed side by side on the same signal. Not a test: run
//   build/bench/audio_bench [--minutes 10] [--repeats 3]
#include <sndfile.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "ethead/audio/decode.h"
#include "ethead/audio/features.h"
#include "ethead/core/config.h"

namespace {
using namespace ethead::audio;

double ThreadCpuSeconds() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

// Best wall-clock and best thread-CPU seconds of `repeats` runs. On a shared
// machine the CPU time is the steadier figure.
struct Timing {
  double wall = 1e300, cpu = 1e300;
};

Timing BestOf(int repeats, const std::function<void()>& fn) {
  Timing best;
  for (int i = 0; i < repeats; ++i) {
    const double c0 = ThreadCpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    const std::chrono::duration<double> dt = std::chrono::steady_clock::now() - t0;
    best.wall = std::min(best.wall, dt.count());
    best.cpu = std::min(best.cpu, ThreadCpuSeconds() - c0);
  }
  return best;
}

// espeak-ng speech (several voices), tiled to `seconds`.
std::vector<float> Speech(const std::string& dir, double seconds) {
  const char* voices[][2] = {{"en+m3", "30"}, {"en+f3", "60"}, {"en-us+m1", "50"}, {"en+f2", "80"}};
  const char* text =
      "The front end turns speech into a log Mel spectrogram, a pitch track and a saliency "
      "profile. Emotional speech moves its pitch far from the speaker's neutral level, and the "
      "masking strategy uses that deviation to decide where to hide information.";
  std::vector<float> one;
  for (auto& v : voices) {
    const std::string wav = dir + "/bench_" + v[0] + ".wav";
    const std::string cmd = std::string("espeak-ng -v ") + v[0] + " -p " + v[1] + " -w " + wav +
                            " \"" + text + "\" 2>/dev/null";
    if (std::system(cmd.c_str()) != 0) {
      std::fprintf(stderr, "espeak-ng failed; install the Debian package espeak-ng\n");
      std::exit(1);
    }
    const auto x = LoadAudio(wav, 16000);
    one.insert(one.end(), x.begin(), x.end());
  }
  std::vector<float> out;
  while (out.size() < seconds * 16000) out.insert(out.end(), one.begin(), one.end());
  out.resize(static_cast<size_t>(seconds * 16000));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  double minutes = 10.0;
  int repeats = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--minutes") minutes = std::atof(argv[i + 1]);
    if (a == "--repeats") repeats = std::atoi(argv[i + 1]);
  }
  const std::string dir = "/tmp";
  const double seconds = minutes * 60.0;
  const std::vector<float> x = Speech(dir, seconds);
  std::printf("signal: %.1f min of espeak-ng speech at 16 kHz, best of %d, one thread\n", minutes,
              repeats);

  // Decoding: the same speech as a 44.1 kHz stereo 16-bit WAV.
  const std::vector<float> x44 = Resample(x, 16000, 44100);
  const std::string wav = dir + "/audio_bench_44k.wav";
  {
    SF_INFO info{};
    info.samplerate = 44100;
    info.channels = 2;
    info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    SNDFILE* f = sf_open(wav.c_str(), SFM_WRITE, &info);
    std::vector<float> st(2 * x44.size());
    for (size_t i = 0; i < x44.size(); ++i) st[2 * i] = st[2 * i + 1] = x44[i];
    sf_writef_float(f, st.data(), static_cast<sf_count_t>(x44.size()));
    sf_close(f);
  }
  const Timing t_decode = BestOf(repeats, [&] { LoadAudio(wav, 16000); });

  FeatureConfig config;
  const auto t_setup0 = std::chrono::steady_clock::now();
  const FeatureExtractor extractor(config);
  const std::chrono::duration<double> t_setup = std::chrono::steady_clock::now() - t_setup0;
  const MelSpectrogram mel(config.mel);
  const F0Tracker f0(config.f0, config.mel.sample_rate);
  const Timing t_mel = BestOf(repeats, [&] { mel.Compute(x); });
  const Timing t_f0 = BestOf(repeats, [&] { f0.Compute(x); });
  const Timing t_all = BestOf(repeats, [&] { extractor.Compute(x); });

  // torchaudio on the same signal and config, in the same run.
  const std::string raw = dir + "/audio_bench_signal.f32";
  std::ofstream(raw, std::ios::binary)
      .write(reinterpret_cast<const char*>(x.data()), x.size() * sizeof(float));
  std::ofstream(dir + "/audio_bench_mel.json") << ethead::ToJson(config.mel).dump();
  const std::string cmd = std::string(ETHEAD_PYTHON) + " " + ETHEAD_SOURCE_DIR +
                          "/bench/mel_torchaudio_bench.py " + raw + " " + dir +
                          "/audio_bench_mel.json " + std::to_string(repeats);
  Timing t_torch{-1.0, -1.0};
  if (FILE* p = popen((cmd + " 2>/dev/null").c_str(), "r")) {
    char line[512];
    while (fgets(line, sizeof(line), p))
      if (std::sscanf(line, "torchaudio_mel_seconds %lf %lf", &t_torch.wall, &t_torch.cpu) == 2)
        break;
    pclose(p);
  }

  std::printf("%-36s %9s %9s %14s\n", "stage", "wall s", "cpu s", "x real time*");
  auto row = [&](const char* name, const Timing& t) {
    std::printf("%-36s %9.3f %9.3f %14.0f\n", name, t.wall, t.cpu, seconds / t.cpu);
  };
  row("decode+resample (44.1k stereo WAV)", t_decode);
  row("mel (ethead, FFTW)", t_mel);
  if (t_torch.cpu > 0) row("mel (torchaudio, 1 thread)", t_torch);
  row("f0 (autocorrelation + Viterbi)", t_f0);
  row("all features (mel+f0+saliency)", t_all);
  std::printf("* from CPU time. Extractor setup (FFTW plans): %.3f s\n", t_setup.count());
  if (t_torch.cpu > 0)
    std::printf("mel speed-up over torchaudio: %.1fx (cpu), %.1fx (wall)\n",
                t_torch.cpu / t_mel.cpu, t_torch.wall / t_mel.wall);
  std::remove(wav.c_str());
  std::remove(raw.c_str());
  return 0;
}
