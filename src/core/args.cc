#include "ethead/core/args.h"

#include <cstdio>
#include <sstream>

#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"

namespace ethead {

ArgParser::ArgParser(std::string program, std::string usage, std::string summary)
    : program_(std::move(program)), usage_(std::move(usage)), summary_(std::move(summary)) {
  AddString("log-level", &log_level_,
            "trace|debug|info|warn|error|off (default: info, "
            "or ETHEAD_LOG_LEVEL)");
  AddFlag("quiet", &quiet_, "no progress display");
  AddInt("threads", &threads_, "CPU threads (default: OMP_NUM_THREADS, else all)");
  AddFlag("help", &help_, "show this help");
}

ArgParser::Option& ArgParser::Add(const std::string& name, const std::string& help,
                                  bool takes_value) {
  for (const auto& o : options_)
    ETHEAD_CHECK(o.name != name, "option --", name, " registered twice");
  Option o;
  o.name = name;
  o.help = help;
  o.takes_value = takes_value;
  options_.push_back(std::move(o));
  return options_.back();
}

void ArgParser::AddFlag(const std::string& name, bool* out, const std::string& help) {
  Add(name, help, false).set = [out](const std::string&) { *out = true; };
}

void ArgParser::AddString(const std::string& name, std::string* out, const std::string& help,
                          bool required) {
  auto& o = Add(name, help, true);
  o.required = required;
  o.metavar = "STR";
  o.set = [out](const std::string& v) { *out = v; };
}

void ArgParser::AddInt(const std::string& name, int64_t* out, const std::string& help) {
  auto& o = Add(name, help, true);
  o.metavar = "N";
  o.set = [out, name](const std::string& v) {
    size_t used = 0;
    try {
      *out = std::stoll(v, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    ETHEAD_CHECK(used == v.size() && !v.empty(), "--", name, ": expected an integer, got '", v,
                 "'");
  };
}

void ArgParser::AddDouble(const std::string& name, double* out, const std::string& help) {
  auto& o = Add(name, help, true);
  o.metavar = "X";
  o.set = [out, name](const std::string& v) {
    size_t used = 0;
    try {
      *out = std::stod(v, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    ETHEAD_CHECK(used == v.size() && !v.empty(), "--", name, ": expected a number, got '", v, "'");
  };
}

void ArgParser::AddRepeated(const std::string& name, std::vector<std::string>* out,
                            const std::string& help) {
  auto& o = Add(name, help + " (repeatable)", true);
  o.metavar = "STR";
  o.set = [out](const std::string& v) { out->push_back(v); };
}

void ArgParser::AddCallback(const std::string& name, const std::string& metavar,
                            const std::string& help, std::function<void(const std::string&)> set) {
  auto& o = Add(name, help, !metavar.empty());
  o.metavar = metavar;
  o.set = std::move(set);
}

bool ArgParser::Parse(int argc, char** argv) {
  for (int i = 0; i < argc; ++i) {
    std::string arg = argv[i];
    if (i == 0 && !positional_.empty() && !arg.empty() && arg[0] != '-')
      arg = "--" + positional_ + "=" + arg;
    ETHEAD_CHECK(arg.rfind("--", 0) == 0 && arg.size() > 2, program_, ": unexpected argument '",
                 arg, "' (see --help)");
    std::string name = arg.substr(2), value;
    bool inline_value = false;
    if (auto eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      inline_value = true;
    }
    Option* opt = nullptr;
    for (auto& o : options_)
      if (o.name == name) opt = &o;
    ETHEAD_CHECK(opt, program_, ": unknown option --", name, " (see --help)");
    if (opt->takes_value) {
      if (!inline_value) {
        ETHEAD_CHECK(i + 1 < argc, program_, ": option --", name, " needs a value");
        value = argv[++i];
      }
    } else {
      ETHEAD_CHECK(!inline_value, program_, ": option --", name, " takes no value");
    }
    opt->seen = true;
    opt->set(value);
  }
  if (help_) {
    std::fputs(Help().c_str(), stdout);
    return false;
  }
  for (const auto& o : options_)
    ETHEAD_CHECK(!o.required || o.seen, program_, ": missing required option --", o.name,
                 " (see --help)");
  for (const auto& o : options_)
    ETHEAD_CHECK(o.name != "threads" || !o.seen || (threads_ >= 1 && threads_ <= 4096), program_,
                 ": --threads must be in [1, 4096], got ", threads_);
  InitLogging(log_level_);
  if (quiet_) Progress::SetQuiet(true);
  ConfigureThreads(static_cast<int>(threads_));
  ConfigureAllocator();
  return true;
}

std::string ArgParser::Help() const {
  std::ostringstream os;
  os << "usage: " << usage_ << "\n\n" << summary_ << "\n\noptions:\n";
  for (const auto& o : options_) {
    std::string left = "  --" + o.name + (o.takes_value ? " " + o.metavar : "");
    os << left;
    os << std::string(left.size() < 28 ? 28 - left.size() : 1, ' ') << o.help
       << (o.required ? " (required)" : "") << "\n";
  }
  if (!epilog_.empty()) os << "\n" << epilog_ << "\n";
  return os.str();
}

}  // namespace ethead
