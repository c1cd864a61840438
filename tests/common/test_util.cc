#include "common/test_util.h"

#include <ATen/ATen.h>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iomanip>
#include <limits>
#include <sstream>
#include <thread>

namespace ethead::testing {

TempDir::TempDir() {
  std::string tmpl = (std::filesystem::temp_directory_path() / "ethead-test-XXXXXX").string();
  path_ = mkdtemp(tmpl.data()) ? tmpl : "";
  if (path_.empty()) ADD_FAILURE() << "mkdtemp failed";
}

TempDir::~TempDir() {
  if (path_.empty()) return;
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::string SourcePath(const std::string& rel) {
  return std::string(ETHEAD_SOURCE_DIR) + "/" + rel;
}

CommandResult RunCommand(const std::string& command) {
  CommandResult r;
  r.command = command;
  // Braces, so that the stderr of every part of a compound command is caught.
  FILE* p = popen(("{ " + command + "\n} 2>&1").c_str(), "r");
  if (!p) {
    r.output = "popen failed";
    return r;
  }
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.exit_code = status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

CommandResult RunRanks(const std::vector<std::string>& args, int world) {
  // A free port: bound, read, released (the run's rank 0 binds it next).
  int port = 0;
  {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd >= 0 && bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
        getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
      port = ntohs(a.sin_port);
    if (fd >= 0) close(fd);
  }
  std::string script, waits = "s=0;";
  for (int r = 0; r < world; ++r) {
    script += "RANK=" + std::to_string(r) + " WORLD_SIZE=" + std::to_string(world) +
              " LOCAL_RANK=" + std::to_string(r) +
              " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " OMP_NUM_THREADS=1 " +
              JoinArgs(args) + " & p" + std::to_string(r) + "=$!; ";
    waits += " wait $p" + std::to_string(r) + " || s=1;";
  }
  return RunCommand(script + waits + " exit $s");
}

CommandResult RunPython(const std::string& script, const std::string& args) {
  return RunCommand(std::string(ETHEAD_PYTHON) + " " + SourcePath("tests/" + script) +
                    (args.empty() ? "" : " " + args));
}

::testing::AssertionResult Succeeded(const CommandResult& result) {
  if (result.ok()) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure()
         << "`" << result.command << "` exited with " << result.exit_code << ":\n"
         << result.output;
}

std::string JoinArgs(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += (s.empty() ? "" : " ") + a;
  return s;
}

pid_t SpawnQuiet(const std::vector<std::string>& args) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int null = open("/dev/null", O_WRONLY);
    dup2(null, 1);
    dup2(null, 2);
    std::vector<char*> argv;
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

::testing::AssertionResult KillWhen(const std::vector<std::string>& args,
                                    const std::function<bool()>& ready, double seconds) {
  const pid_t pid = SpawnQuiet(args);
  if (pid <= 0) return ::testing::AssertionFailure() << "cannot start " << JoinArgs(args);
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    if (ready()) {
      kill(pid, SIGKILL);
      int status = 0;
      waitpid(pid, &status, 0);
      return ::testing::AssertionSuccess();
    }
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid)
      return ::testing::AssertionFailure()
             << JoinArgs(args) << " ended (status " << status << ") before it was killed";
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  return ::testing::AssertionFailure()
         << "the condition did not hold within " << seconds << " s of " << JoinArgs(args);
}

std::vector<Json> LogRecords(const std::string& log_jsonl, const std::string& type) {
  std::vector<Json> out;
  std::ifstream f(log_jsonl);
  EXPECT_TRUE(f) << "cannot read " << log_jsonl;
  std::string line;
  while (std::getline(f, line)) {
    const Json j = Json::parse(line);
    if (j.value("type", "") == type) out.push_back(j);
  }
  return out;
}

Json LastJsonLine(const std::string& output) {
  std::istringstream in(output);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty() && line[0] == '{') last = line;
  return Json::parse(last);
}

double MeanOf(const std::vector<Json>& records, size_t from, size_t to, const std::string& key,
              const std::string& sub) {
  EXPECT_LT(from, to);
  EXPECT_LE(to, records.size());
  double s = 0;
  for (size_t i = from; i < to && i < records.size(); ++i)
    s += (sub.empty() ? records[i][key] : records[i][key][sub]).get<double>();
  return s / static_cast<double>(to - from);
}

bool HaveProgram(const std::string& name) {
  return RunCommand("command -v " + name + " >/dev/null").ok();
}

namespace {

std::string ShapeString(const std::vector<int64_t>& shape) {
  std::ostringstream s;
  s << "[";
  for (size_t i = 0; i < shape.size(); ++i) s << (i ? ", " : "") << shape[i];
  s << "]";
  return s.str();
}

// The multi-dimensional index of flat element `k` of a row-major `shape`.
std::string IndexString(int64_t k, const std::vector<int64_t>& shape) {
  std::vector<int64_t> idx(shape.size());
  for (size_t d = shape.size(); d-- > 0;) {
    idx[d] = shape[d] > 0 ? k % shape[d] : 0;
    k = shape[d] > 0 ? k / shape[d] : 0;
  }
  return ShapeString(idx);
}

std::vector<int64_t> ShapeOf(const at::Tensor& t) {
  return std::vector<int64_t>(t.sizes().begin(), t.sizes().end());
}

std::vector<double> ValuesOf(const at::Tensor& t) {
  const at::Tensor c = t.detach().to(at::kCPU, at::kDouble).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

}  // namespace

::testing::AssertionResult AllCloseFlat(const std::vector<double>& actual,
                                        const std::vector<double>& expected,
                                        const std::vector<int64_t>& shape, double atol,
                                        double rtol) {
  if (!(atol >= 0) || !(rtol >= 0))
    return ::testing::AssertionFailure()
           << "AllClose: atol " << atol << " and rtol " << rtol << " must be >= 0";
  if (actual.size() != expected.size())
    return ::testing::AssertionFailure()
           << "AllClose: " << actual.size() << " values against " << expected.size() << " expected";
  const size_t n = actual.size();
  double max_abs = 0, max_rel = 0, worst_excess = 0;
  int64_t worst = -1, outside = 0, nans = 0;
  for (size_t k = 0; k < n; ++k) {
    const double a = actual[k], e = expected[k];
    const double bound = atol + rtol * std::abs(e);
    double err = 0, excess;
    bool close;
    if (std::isnan(a) || std::isnan(e)) {
      ++nans;
      close = false;
      excess = std::numeric_limits<double>::infinity();
    } else if (!std::isfinite(a) || !std::isfinite(e)) {  // as torch: only equal infinities
      close = a == e;
      err = close ? 0 : std::numeric_limits<double>::infinity();
      excess = close ? -bound : err;
    } else {
      err = std::abs(a - e);
      close = err <= bound;
      excess = err - bound;
    }
    outside += !close;
    max_abs = std::max(max_abs, err);
    if (e != 0 && std::isfinite(e)) max_rel = std::max(max_rel, err / std::abs(e));
    if (worst < 0 || excess > worst_excess) {
      worst = static_cast<int64_t>(k);
      worst_excess = excess;
    }
  }
  std::ostringstream m;
  m << std::setprecision(4) << (outside == 0 ? "all " : "") << (outside == 0 ? n : outside)
    << " of " << n << " elements " << (outside == 0 ? "within" : "outside")
    << " |a - e| <= " << atol << " + " << rtol << " * |e| (shape " << ShapeString(shape)
    << "); max abs error " << max_abs << ", max rel error " << max_rel;
  if (nans > 0) m << "; " << nans << " NaN element(s)";
  if (worst >= 0)
    m << std::setprecision(17) << "; worst at " << IndexString(worst, shape) << ": actual "
      << actual[worst] << ", expected " << expected[worst];
  ::testing::AssertionResult r =
      outside == 0 ? ::testing::AssertionSuccess() : ::testing::AssertionFailure();
  r << m.str();
  return r;
}

::testing::AssertionResult AllClose(const at::Tensor& actual, const at::Tensor& expected,
                                    double atol, double rtol) {
  if (!actual.defined() || !expected.defined())
    return ::testing::AssertionFailure() << "AllClose: an undefined tensor";
  if (actual.sizes() != expected.sizes())
    return ::testing::AssertionFailure() << "AllClose: shape " << ShapeString(ShapeOf(actual))
                                         << " against expected " << ShapeString(ShapeOf(expected));
  return AllCloseFlat(ValuesOf(actual), ValuesOf(expected), ShapeOf(actual), atol, rtol);
}

::testing::AssertionResult AllClose(const std::vector<double>& actual,
                                    const std::vector<double>& expected, double atol, double rtol) {
  return AllCloseFlat(actual, expected, {static_cast<int64_t>(actual.size())}, atol, rtol);
}

::testing::AssertionResult AllClose(const std::vector<float>& actual,
                                    const std::vector<double>& expected, double atol, double rtol) {
  return AllClose(std::vector<double>(actual.begin(), actual.end()), expected, atol, rtol);
}

::testing::AssertionResult AllClose(const std::vector<float>& actual,
                                    const std::vector<float>& expected, double atol, double rtol) {
  return AllClose(std::vector<double>(actual.begin(), actual.end()),
                  std::vector<double>(expected.begin(), expected.end()), atol, rtol);
}

}  // namespace ethead::testing
