// The work loop of the batch commands (`ethead features`, `embed`, `infer`):
// one input file and the output it becomes per job, run with progress; a job
// that fails is logged, recorded and skipped, and the others go on. The
// command then reports how many succeeded and which failed, and exits 1 when
// any did.
#ifndef ETHEAD_CORE_JOBS_H_
#define ETHEAD_CORE_JOBS_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace ethead {

class Progress;

// One input file and the output it becomes.
struct FileJob {
  std::string input, output;
};

class JobRunner {
 public:
  // `command` names the command in the summary ("ethead infer").
  JobRunner(std::string command, int64_t jobs);
  ~JobRunner();

  // Runs fn(); an ethead::Error escaping it is logged, recorded with the
  // job's input named, and swallowed. With `finished` the job counts as done
  // for the progress display (a job run in two parts passes false first).
  // Returns whether fn succeeded.
  bool Run(const FileJob& job, const std::function<void()>& fn, bool finished = true);

  // Prints "<ok> of <n> file(s) -> '<output>'<detail>" on stdout and the
  // failures on stderr; returns the exit code: 0, or 1 when any job failed.
  int Finish(const std::string& output, const std::string& detail = "");

  const std::vector<std::string>& failures() const { return failures_; }

 private:
  std::string command_;
  int64_t jobs_;
  std::unique_ptr<Progress> progress_;
  std::vector<std::string> failures_;
};

}  // namespace ethead

#endif  // ETHEAD_CORE_JOBS_H_
