// Progress of a long loop on stderr: count, rate and ETA, redrawn at most ten
// times a second. Silent when stderr is not a terminal or when SetQuiet(true)
// was called (`--quiet`); Finish() then logs one summary line at debug level.
// Advance() is safe to call from several threads.
#ifndef ETHEAD_CORE_PROGRESS_H_
#define ETHEAD_CORE_PROGRESS_H_

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace ethead {

class Progress {
 public:
  // `total` <= 0 means unknown: no percentage and no ETA.
  Progress(std::string label, int64_t total, std::string unit = "it");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Advance(int64_t n = 1);
  // Extra text shown after the rate, e.g. "loss 0.123".
  void SetStatus(std::string status);
  void Finish();

  int64_t count() const { return count_.load(); }
  double ElapsedSeconds() const;

  static void SetQuiet(bool quiet);
  static bool Enabled();  // not quiet and stderr is a terminal

  // "1:02:03" / "2:03" for an ETA in seconds.
  static std::string FormatDuration(double seconds);
  // The line Advance draws, for a given state (exposed for tests).
  static std::string FormatLine(const std::string& label, int64_t count, int64_t total,
                                double elapsed_s, const std::string& unit,
                                const std::string& status);

 private:
  void Draw(bool final);
  std::string label_, unit_, status_;
  int64_t total_;
  std::atomic<int64_t> count_{0};
  std::chrono::steady_clock::time_point start_, last_draw_;
  std::mutex mu_;
  bool finished_ = false;
  bool enabled_;
};

}  // namespace ethead

#endif  // ETHEAD_CORE_PROGRESS_H_
