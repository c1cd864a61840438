#include "ethead/core/jobs.h"

#include <cstdio>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"

namespace ethead {

JobRunner::JobRunner(std::string command, int64_t jobs)
    : command_(std::move(command)),
      jobs_(jobs),
      progress_(std::make_unique<Progress>(command_, jobs, "files")) {}

JobRunner::~JobRunner() = default;

bool JobRunner::Run(const FileJob& job, const std::function<void()>& fn, bool finished) {
  bool ok = true;
  try {
    fn();
  } catch (const Error& e) {
    std::string message = e.what();
    // Name the input unless the error already does.
    if (message.find(job.input) == std::string::npos) message = "'" + job.input + "': " + message;
    spdlog::warn("skipped: {}", message);
    failures_.push_back(message);
    ok = false;
  }
  // A failed job is done whatever part of it failed.
  if (finished || !ok) progress_->Advance();
  return ok;
}

int JobRunner::Finish(const std::string& output, const std::string& detail) {
  progress_->Finish();
  const auto failed = static_cast<int64_t>(failures_.size());
  std::printf("%lld of %lld file(s) -> '%s'%s\n", static_cast<long long>(jobs_ - failed),
              static_cast<long long>(jobs_), output.c_str(), detail.c_str());
  std::fflush(stdout);
  if (failures_.empty()) return 0;
  std::fprintf(stderr, "%s: %lld of %lld file(s) failed:\n", command_.c_str(),
               static_cast<long long>(failed), static_cast<long long>(jobs_));
  for (const auto& f : failures_) std::fprintf(stderr, "  %s\n", f.c_str());
  return 1;
}

}  // namespace ethead
