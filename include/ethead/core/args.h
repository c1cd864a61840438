// Command-line parsing for the tools: long options (--name value or
// --name=value), flags, repeatable options and an optional usage epilog with
// examples. Every subcommand also takes the common options --log-level,
// --quiet and --help.
#ifndef ETHEAD_CORE_ARGS_H_
#define ETHEAD_CORE_ARGS_H_

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace ethead {

class ArgParser {
 public:
  // `usage` is the synopsis line after the program name, e.g.
  // "features --input <file|folder> --output <path> [options]".
  ArgParser(std::string program, std::string usage, std::string summary);

  void AddFlag(const std::string& name, bool* out, const std::string& help);
  void AddString(const std::string& name, std::string* out, const std::string& help,
                 bool required = false);
  void AddInt(const std::string& name, int64_t* out, const std::string& help);
  void AddDouble(const std::string& name, double* out, const std::string& help);
  // May be given several times; each occurrence appends.
  void AddRepeated(const std::string& name, std::vector<std::string>* out, const std::string& help);
  // An option whose value (none when `metavar` is empty: a flag) goes to
  // `set` as it comes; for bindings such as core/config_args.h.
  void AddCallback(const std::string& name, const std::string& metavar, const std::string& help,
                   std::function<void(const std::string&)> set);
  void SetEpilog(std::string text) { epilog_ = std::move(text); }
  // A first argument that is not an option is the value of --`name`
  // (`ethead view seq.npz ...` is `ethead view --input seq.npz ...`).
  void SetPositional(std::string name) { positional_ = std::move(name); }

  // Returns false when --help was asked for (the help text is on stdout).
  // Throws ethead::Error for unknown options, missing values or required
  // options, and values that do not parse. Applies --log-level, --quiet and --threads.
  bool Parse(int argc, char** argv);
  std::string Help() const;

 private:
  struct Option {
    std::string name, help, metavar;
    bool takes_value = true, required = false, seen = false;
    std::function<void(const std::string&)> set;
  };
  Option& Add(const std::string& name, const std::string& help, bool takes_value);
  std::string program_, usage_, summary_, epilog_, positional_;
  std::vector<Option> options_;
  std::string log_level_;
  int64_t threads_ = 0;
  bool quiet_ = false, help_ = false;
};

}  // namespace ethead

#endif  // ETHEAD_CORE_ARGS_H_
