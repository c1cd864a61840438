// Command-line options bound to a config struct (core/config.h), as sherpa's
// Register binds its configs: a command that has a config takes
// `--config FILE` and `--set key.sub=value`, and each of its own options is
// one line naming the config key it sets, so the key's default is the one
// the help text prints:
//
//   ArgParser args(...);
//   ConfigArgs<pipeline::InferenceOptions> cfg(args);
//   cfg.Option("steps", "sampler.sampling_steps", "DDIM steps; 0: all");
//   cfg.Flag("bf16", "execution.bf16", true, "bfloat16 denoisers on CUDA");
//   if (!args.Parse(argc, argv)) return 0;
//   const auto options = cfg.Resolve();
//
// Resolve applies the struct's defaults, then the --config file, then the
// bound options and --set assignments in command-line order (a later one
// wins), then validates. Errors name the key, the value and the file.
#ifndef ETHEAD_CORE_CONFIG_ARGS_H_
#define ETHEAD_CORE_CONFIG_ARGS_H_

#include <optional>
#include <string>
#include <vector>

#include "ethead/core/args.h"
#include "ethead/core/config.h"

namespace ethead {

// The default of `key` ("a.b.c") in `defaults` as a help text shows it:
// strings bare (an empty one as ""), other values as JSON; nullopt when the
// key is absent.
std::optional<std::string> DefaultText(const Json& defaults, const std::string& key);

template <typename T>
class ConfigArgs {
 public:
  explicit ConfigArgs(ArgParser& args, const std::string& config_help =
                                           "JSON config file (keys as --set takes them)")
      : ConfigArgs(args, Defaults(), config_help) {}
  // `defaults`: the values before the --config file (a command may start
  // from other values than the struct's own).
  ConfigArgs(ArgParser& args, const T& defaults, const std::string& config_help)
      : args_(args), defaults_(defaults), defaults_json_(ToJson(defaults_)) {
    args_.AddString("config", &file_, config_help);
    args_.AddCallback("set", "KEY=VALUE", "override one config key, e.g. --set a.b=1 (repeatable)",
                      [this](const std::string& v) { sets_.push_back(v); });
  }

  // --name VALUE sets `key` (the value parsed as --set parses it).
  void Option(const std::string& name, const std::string& key, const std::string& help) {
    const std::optional<std::string> d = DefaultText(defaults_json_, key);
    ETHEAD_CHECK(d.has_value(), "--", name, ": no config key '", key, "'");
    args_.AddCallback(name, "VALUE", help + " [" + key + "; default: " + *d + "]",
                      [this, key](const std::string& v) { sets_.push_back(key + "=" + v); });
  }

  // --name sets the boolean `key` to `value`.
  void Flag(const std::string& name, const std::string& key, bool value, const std::string& help) {
    args_.AddCallback(name, "", help + " [" + key + " = " + (value ? "true" : "false") + "]",
                      [this, key, value](const std::string&) {
                        sets_.push_back(key + "=" + (value ? "true" : "false"));
                      });
  }

  // The config file to read when --config was not given (e.g. a resumed
  // run's own config.json).
  void SetDefaultFile(const std::string& file) {
    if (file_.empty()) file_ = file;
  }
  T Resolve() const { return ResolveConfig<T>(file_, sets_, defaults_); }

 private:
  static T Defaults() {
    T t;  // a named object, not T{} as an argument (see FromJson)
    return t;
  }
  ArgParser& args_;
  T defaults_;
  Json defaults_json_;
  std::string file_;
  std::vector<std::string> sets_;
};

}  // namespace ethead

#endif  // ETHEAD_CORE_CONFIG_ARGS_H_
