// Command-line options bound to config keys (core/config_args.h) and the
// batch commands' job loop (core/jobs.h).
#include "ethead/core/config_args.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/core/jobs.h"

namespace ethead {
namespace {

struct Inner {
  int64_t steps = 7;
  std::string kind = "ddpm";
  template <typename V>
  void Fields(V& v) {
    v("steps", steps);
    v("kind", kind);
  }
};

struct Outer {
  Inner sampler;
  bool graphs = true;
  std::string path;
  template <typename V>
  void Fields(V& v) {
    v("sampler", sampler);
    v("graphs", graphs);
    v("path", path);
  }
  void Validate() const { ETHEAD_CHECK(sampler.steps >= 0, "sampler.steps: must be >= 0"); }
};

bool Parse(ArgParser& p, std::vector<std::string> args) {
  std::vector<char*> argv;
  for (auto& s : args) argv.push_back(s.data());
  return p.Parse(static_cast<int>(argv.size()), argv.data());
}

TEST(ConfigArgs, FlagsSetTheirKeysAndTheLaterAssignmentWins) {
  ArgParser p("ethead x", "x", "test");
  ConfigArgs<Outer> cfg(p);
  cfg.Option("steps", "sampler.steps", "sampling steps");
  cfg.Option("sampler", "sampler.kind", "ddpm | ddim");
  cfg.Flag("no-graphs", "graphs", false, "eager");
  ASSERT_TRUE(Parse(p, {"--steps", "25", "--sampler", "ddim", "--no-graphs", "--set",
                        "sampler.steps=30", "--steps=40", "--log-level", "warn"}));
  const Outer o = cfg.Resolve();
  EXPECT_EQ(o.sampler.steps, 40);  // --steps 25, --set 30, --steps 40: in command-line order
  EXPECT_EQ(o.sampler.kind, "ddim");
  EXPECT_FALSE(o.graphs);
}

TEST(ConfigArgs, DefaultsComeFromTheStructAndShowInTheHelp) {
  ArgParser p("ethead x", "x", "test");
  ConfigArgs<Outer> cfg(p);
  cfg.Option("steps", "sampler.steps", "sampling steps");
  cfg.Option("path", "path", "a path");
  const std::string help = p.Help();
  EXPECT_NE(help.find("[sampler.steps; default: 7]"), std::string::npos) << help;
  EXPECT_NE(help.find("[path; default: \"\"]"), std::string::npos) << help;
  EXPECT_NE(help.find("--config"), std::string::npos);
  EXPECT_NE(help.find("--set"), std::string::npos);
  ASSERT_TRUE(Parse(p, {"--log-level", "warn"}));
  EXPECT_EQ(cfg.Resolve().sampler.steps, 7);
  EXPECT_EQ(cfg.Resolve().sampler.kind, "ddpm");
}

TEST(ConfigArgs, BadKeysAndValuesAreErrors) {
  ArgParser p("ethead x", "x", "test");
  ConfigArgs<Outer> cfg(p);
  EXPECT_THROW(cfg.Option("x", "sampler.nope", "no such key"), Error);
  cfg.Option("steps", "sampler.steps", "sampling steps");
  ASSERT_TRUE(Parse(p, {"--steps", "many", "--log-level", "warn"}));
  try {
    cfg.Resolve();
    ADD_FAILURE() << "a string for an integer key was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("sampler.steps"), std::string::npos) << e.what();
  }
  ArgParser q("ethead x", "x", "test");
  ConfigArgs<Outer> c2(q);
  c2.Option("steps", "sampler.steps", "sampling steps");
  ASSERT_TRUE(Parse(q, {"--steps", "-1", "--log-level", "warn"}));
  EXPECT_THROW(c2.Resolve(), Error);  // Validate() runs
}

TEST(ConfigArgs, DefaultTextWalksTheKeyPath) {
  const Json j = ToJson(Outer{});
  EXPECT_EQ(DefaultText(j, "sampler.kind").value(), "ddpm");
  EXPECT_EQ(DefaultText(j, "sampler.steps").value(), "7");
  EXPECT_EQ(DefaultText(j, "graphs").value(), "true");
  EXPECT_FALSE(DefaultText(j, "sampler.kind.x").has_value());
  EXPECT_FALSE(DefaultText(j, "missing").has_value());
}

TEST(JobRunner, RecordsFailuresNamingTheInputOnceAndSetsTheExitCode) {
  JobRunner ok("ethead t", 2);
  EXPECT_TRUE(ok.Run({"a.wav", "a.npz"}, [] {}));
  EXPECT_TRUE(ok.Run({"b.wav", "b.npz"}, [] {}));
  EXPECT_EQ(ok.Finish("out"), 0);

  JobRunner r("ethead t", 3);
  EXPECT_TRUE(r.Run({"a.wav", "a.npz"}, [] {}));
  EXPECT_FALSE(r.Run({"b.wav", "b.npz"}, [] { ETHEAD_FAIL("decoder says no"); }));
  EXPECT_FALSE(r.Run({"c.wav", "c.npz"}, [] { ETHEAD_FAIL("'c.wav': too short"); }));
  ASSERT_EQ(r.failures().size(), 2u);
  EXPECT_EQ(r.failures()[0], "'b.wav': decoder says no");
  EXPECT_EQ(r.failures()[1], "'c.wav': too short");  // already named: not twice
  EXPECT_EQ(r.Finish("out"), 1);
}

TEST(ArgParser, APositionalFirstArgumentIsTheNamedOption) {
  std::string input, output;
  ArgParser p("ethead x", "x", "test");
  p.AddString("input", &input, "in", true);
  p.AddString("output", &output, "out");
  p.SetPositional("input");
  ASSERT_TRUE(Parse(p, {"seq=1.npz", "--output", "a.html", "--log-level", "warn"}));
  EXPECT_EQ(input, "seq=1.npz");
  EXPECT_EQ(output, "a.html");
  // Only the first argument, and never without SetPositional.
  ArgParser q("ethead x", "x", "test");
  q.AddString("input", &input, "in");
  q.SetPositional("input");
  EXPECT_THROW(Parse(q, {"--input", "a", "b"}), Error);
  ArgParser r("ethead x", "x", "test");
  r.AddString("input", &input, "in");
  EXPECT_THROW(Parse(r, {"a.npz"}), Error);
}

}  // namespace
}  // namespace ethead
