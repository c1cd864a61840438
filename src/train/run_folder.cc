#include "ethead/train/run_folder.h"

#include <ATen/Context.h>
#include <ATen/core/Generator.h>
#include <ATen/ops/empty.h>
#include <ATen/ops/stack.h>
#include <errno.h>
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/io/tensorboard.h"

namespace ethead::train {

void StepWindow::Add(const Terms& terms) {
  if (steps_ == 0) {
    names_.clear();
    sums_.clear();
    for (const auto& [name, t] : terms) {
      names_.push_back(name);
      sums_.push_back(t.detach().to(at::kDouble));
    }
  } else {
    ETHEAD_CHECK(terms.size() == names_.size(), "StepWindow: ", terms.size(),
                 " terms after a first step of ", names_.size());
    for (size_t i = 0; i < terms.size(); ++i) {
      ETHEAD_CHECK(terms[i].first == names_[i], "StepWindow: term '", terms[i].first,
                   "' where the first step had '", names_[i], "'");
      sums_[i].add_(terms[i].second.detach());
    }
  }
  ++steps_;
}

std::vector<std::pair<std::string, double>> StepWindow::Means(
    const std::function<at::Tensor(const at::Tensor&)>& reduce) const {
  std::vector<std::pair<std::string, double>> out;
  if (steps_ == 0) return out;
  at::Tensor sums = at::stack(sums_);
  if (reduce) sums = reduce(sums);
  const at::Tensor m = sums.cpu().div(static_cast<double>(steps_));
  const double* p = m.data_ptr<double>();
  for (size_t i = 0; i < names_.size(); ++i) out.emplace_back(names_[i], p[i]);
  return out;
}

double StepWindow::StepsPerSecond() const {
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return steps_ / std::max(secs, 1e-9);
}

void StepWindow::Reset() {
  names_.clear();
  sums_.clear();
  steps_ = 0;
  start_ = std::chrono::steady_clock::now();
}

namespace fs = std::filesystem;

namespace {

std::string Hex(const at::Tensor& bytes) {
  const at::Tensor b = bytes.contiguous().to(at::kByte);
  static const char* digits = "0123456789abcdef";
  std::string s;
  s.reserve(b.numel() * 2);
  const uint8_t* p = b.data_ptr<uint8_t>();
  for (int64_t i = 0; i < b.numel(); ++i) {
    s.push_back(digits[p[i] >> 4]);
    s.push_back(digits[p[i] & 15]);
  }
  return s;
}

at::Tensor Unhex(const std::string& s, const char* what, const std::string& origin) {
  ETHEAD_CHECK(s.size() % 2 == 0 && s.find_first_not_of("0123456789abcdefABCDEF") == s.npos, "'",
               origin, "': ", what, " is not a hex string");
  at::Tensor t = at::empty({static_cast<int64_t>(s.size() / 2)}, at::kByte);
  uint8_t* p = t.data_ptr<uint8_t>();
  for (size_t i = 0; i + 1 < s.size(); i += 2) p[i / 2] = std::stoi(s.substr(i, 2), nullptr, 16);
  return t;
}

std::string HostName() {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0) return "unknown";
  return host;
}

}  // namespace

RunFolder::RunFolder(std::string dir, bool resume, bool writer)
    : dir_(std::move(dir)), writer_(writer) {
  try {
    Open(resume);
    // The writer's event file (io/tensorboard.h): made on its first event.
    if (writer_) events_ = std::make_unique<io::EventWriter>(dir_);
  } catch (...) {
    // The destructor does not run for a constructor that throws.
    if (lock_fd_ >= 0) close(lock_fd_);
    throw;
  }
}

bool IsOutOfMemory(const std::exception& e) {
  const std::string what = e.what();
  return what.find("can't allocate memory") != std::string::npos ||
         what.find("out of memory") != std::string::npos;
}

void ThrowOutOfMemory(const std::string& context, const std::exception& e) {
  std::string what = dynamic_cast<const std::bad_alloc*>(&e) ? "std::bad_alloc" : e.what();
  what = what.substr(0, what.find('\n'));  // LibTorch appends its C++ stack
  ETHEAD_FAIL(context, ": out of memory (", what,
              "); lower the batch (train.batch) or the model size, or use a larger device");
}

void RunFolder::Open(bool resume) {
  const fs::path run = dir_;
  if (resume) {
    ETHEAD_CHECK(!io::ListCheckpoints(dir_).empty(), "--resume: run folder '", dir_,
                 "' has no checkpoint (checkpoints/step_<N>)");
    if (writer_) Lock();
    // Listed after the lock: no other writer adds one from here on.
    resume_from_ = io::ListCheckpoints(dir_).back().second;
    // A writer killed mid-checkpoint leaves only its temporary folder.
    if (writer_)
      for (const auto& e : fs::directory_iterator(run / "checkpoints"))
        if (e.path().filename().string().find(".tmp-") != std::string::npos) {
          spdlog::warn("removing the unfinished checkpoint '{}'", e.path().string());
          fs::remove_all(e.path());
        }
  } else {
    auto check_fresh = [&] {
      ETHEAD_CHECK(io::ListCheckpoints(dir_).empty(), "run folder '", dir_,
                   "' already holds checkpoints: pass --resume to continue it, or choose another "
                   "--output");
    };
    // A folder with a lock file is a run folder: its writer, if one is
    // alive, is the news. Otherwise nothing is created in a folder that
    // holds checkpoints, nor in someone else's folder: a fresh run writes
    // config.json and log.jsonl, which would replace the user's files.
    if (writer_ && fs::exists(run / "run.lock")) Lock();
    check_fresh();
    if (writer_ && lock_fd_ < 0) {
      io::ClaimOutputFolder(dir_, "ethead run folder");
      Lock();
      check_fresh();
    }
  }
}

RunFolder::~RunFolder() {
  if (lock_fd_ >= 0) close(lock_fd_);  // releases the flock
}

void RunFolder::Lock() {
  const std::string path = (fs::path(dir_) / "run.lock").string();
  lock_fd_ = open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  ETHEAD_CHECK(lock_fd_ >= 0, "run folder '", dir_, "': cannot open the lock file '", path,
               "': ", std::strerror(errno));
  if (flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    close(lock_fd_);
    lock_fd_ = -1;
    ETHEAD_CHECK(err == EWOULDBLOCK, "run folder '", dir_, "': cannot lock '", path,
                 "': ", std::strerror(err));
    std::string owner = "an unknown process";
    try {
      const Json j = Json::parse(io::ReadFile(path));
      owner = "pid " + std::to_string(j.at("pid").get<int64_t>()) + " on host " +
              j.at("host").get<std::string>();
    } catch (const std::exception&) {
      // The owner has locked but not yet written its name.
    }
    ETHEAD_CHECK(false, "run folder '", dir_, "' is being written by another process (", owner,
                 ", lock file '", path,
                 "'): one writer per run folder; wait for it to end or choose another --output");
  }
  const std::string me =
      Json{{"pid", static_cast<int64_t>(getpid())}, {"host", HostName()}}.dump() + "\n";
  const bool ok = ftruncate(lock_fd_, 0) == 0 &&
                  pwrite(lock_fd_, me.data(), me.size(), 0) == static_cast<ssize_t>(me.size());
  ETHEAD_CHECK(ok, "run folder '", dir_, "': cannot write the lock file '", path,
               "': ", std::strerror(errno));
}

void RunFolder::Start(const Json& config) {
  if (!writer_) return;
  const fs::path run = dir_;
  io::WriteFileAtomic((run / "config.json").string(), config.dump(2) + "\n");
  fs::remove(run / "log.jsonl");
  // What an earlier start of this run left in its event files is dropped
  // from TensorBoard's view, as log.jsonl is.
  events_->SessionStart(0);
}

void RunFolder::RecordStart(const Json& provenance) {
  if (!writer_) return;
  const std::string path = (fs::path(dir_) / "provenance.json").string();
  Json starts = Json::array();
  if (!resume_from_.empty() && fs::exists(path)) {
    try {
      const Json j = LoadJsonFile(path);
      if (j.contains("starts") && j["starts"].is_array()) starts = j["starts"];
    } catch (const Error& e) {
      spdlog::warn("'{}' is unreadable ({}): its earlier starts are not kept", path, e.what());
    }
  }
  starts.push_back(provenance);
  io::WriteFileAtomic(path, Json{{"starts", starts}}.dump(2) + "\n");
}

void RunFolder::Log(const Json& record) {
  if (!writer_) return;
  events_->AddRecord(record.value("type", std::string("log")), record);
  const fs::path path = fs::path(dir_) / "log.jsonl";
  const std::string line = record.dump() + "\n";
  std::ofstream f(path, std::ios::app);
  f << line;
  f.flush();
  ETHEAD_CHECK(f.good(), "cannot append to '", path.string(), "'");
}

void RunFolder::TruncateLog(int64_t step) {
  const fs::path path = fs::path(dir_) / "log.jsonl";
  if (!writer_) return;
  events_->SessionStart(step + 1);
  if (!fs::exists(path)) return;
  std::ifstream in(path);
  std::string line, kept;
  while (std::getline(in, line)) {
    try {
      if (Json::parse(line).value("step", int64_t{0}) <= step) kept += line + "\n";
    } catch (const std::exception&) {
      // A line cut by the kill: dropped.
    }
  }
  io::WriteFileAtomic(path.string(), kept);
}

Json RunFolder::RngState(c10::Device device) {
  Json j = {{"cpu_rng", Hex(at::detail::getDefaultCPUGenerator().get_state())}};
  if (device.is_cuda())
    j["cuda_rng"] = Hex(at::globalContext().defaultGenerator(device).get_state());
  return j;
}

void RunFolder::RestoreRng(const Json& state, c10::Device device, const std::string& origin) {
  ETHEAD_CHECK(state.contains("cpu_rng") && state["cpu_rng"].is_string(), "'", origin,
               "': no \"cpu_rng\" string");
  // Generators are handles: a copy sets the global one's state.
  at::Generator cpu_gen = at::detail::getDefaultCPUGenerator();
  cpu_gen.set_state(Unhex(state["cpu_rng"].get<std::string>(), "cpu_rng", origin));
  if (device.is_cuda() && state.contains("cuda_rng")) {
    at::Generator cuda_gen = at::globalContext().defaultGenerator(device);
    cuda_gen.set_state(Unhex(state["cuda_rng"].get<std::string>(), "cuda_rng", origin));
  }
}

std::string RunFolder::SaveCheckpoint(int64_t step, io::Checkpoint ckpt, c10::Device device,
                                      int64_t keep) {
  if (!writer_) return "";
  ckpt.state.update(RngState(device));
  const fs::path run = dir_;
  const fs::path dir = run / "checkpoints" / io::CheckpointDirName(step);
  io::SaveCheckpoint(dir.string(), ckpt);
  auto list = io::ListCheckpoints(dir_);
  while (static_cast<int64_t>(list.size()) > keep) {
    // Renamed first, so a kill during the removal leaves no partial checkpoint.
    fs::path doomed = list.front().second;
    doomed += ".tmp-removing";
    fs::rename(list.front().second, doomed);
    fs::remove_all(doomed);
    list.erase(list.begin());
  }
  spdlog::debug("checkpoint '{}'", dir.string());
  return dir.string();
}

}  // namespace ethead::train
