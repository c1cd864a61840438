#include "ethead/core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"

namespace ethead {
namespace {
std::atomic<bool> g_quiet{false};
}

void Progress::SetQuiet(bool quiet) { g_quiet = quiet; }
bool Progress::Enabled() { return !g_quiet && isatty(fileno(stderr)); }

Progress::Progress(std::string label, int64_t total, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), enabled_(Enabled()) {
  start_ = last_draw_ = std::chrono::steady_clock::now();
}

Progress::~Progress() {
  if (!finished_) Finish();
}

double Progress::ElapsedSeconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::Advance(int64_t n) {
  count_ += n;
  if (!enabled_) return;
  auto now = std::chrono::steady_clock::now();
  std::unique_lock<std::mutex> lock(mu_, std::try_to_lock);
  if (!lock.owns_lock()) return;
  if (now - last_draw_ < std::chrono::milliseconds(100) && count_ != total_) return;
  last_draw_ = now;
  Draw(false);
}

void Progress::SetStatus(std::string status) {
  std::lock_guard<std::mutex> lock(mu_);
  status_ = std::move(status);
}

void Progress::Finish() {
  std::lock_guard<std::mutex> lock(mu_);
  if (finished_) return;
  finished_ = true;
  if (enabled_) {
    Draw(true);
  } else {
    spdlog::debug("{}", FormatLine(label_, count_, total_, ElapsedSeconds(), unit_, status_));
  }
}

void Progress::Draw(bool final) {
  std::string line = FormatLine(label_, count_, total_, ElapsedSeconds(), unit_, status_);
  std::fprintf(stderr, "\r\033[K%s%s", line.c_str(), final ? "\n" : "");
  std::fflush(stderr);
}

std::string Progress::FormatDuration(double seconds) {
  if (!(seconds >= 0) || seconds > 1e7) return "?";
  auto s = static_cast<int64_t>(seconds + 0.5);
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof(buf), "%lld:%02lld:%02lld", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60), static_cast<long long>(s % 60));
  else
    std::snprintf(buf, sizeof(buf), "%lld:%02lld", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  return buf;
}

std::string Progress::FormatLine(const std::string& label, int64_t count, int64_t total,
                                 double elapsed_s, const std::string& unit,
                                 const std::string& status) {
  const double rate = elapsed_s > 0 ? count / elapsed_s : 0.0;
  char rate_buf[32];
  std::snprintf(rate_buf, sizeof(rate_buf), rate >= 100 ? "%.0f" : "%.2f", rate);
  std::string line = label + " " + std::to_string(count);
  if (total > 0) {
    char pct[16];
    std::snprintf(pct, sizeof(pct), "%.1f%%", 100.0 * count / total);
    line += "/" + std::to_string(total) + " (" + pct + ")";
  }
  line += StrCat(" ", rate_buf, " ", unit, "/s elapsed ", FormatDuration(elapsed_s));
  if (total > 0) {
    const double eta = rate > 0 ? (total - count) / rate : -1;
    line += " ETA " + FormatDuration(eta);
  }
  if (!status.empty()) line += " " + status;
  return line;
}

}  // namespace ethead
