// Config structs: defaults, JSON round trip, user files, --set overrides and
// the errors that name the bad key, value and file.
#include "ethead/core/config.h"

#include <gtest/gtest.h>

#include "common/test_util.h"
#include "ethead/io/file_util.h"

namespace ethead {
namespace {

using ethead::testing::TempDir;

struct Inner {
  int n_fft = 512;
  double f_min = 0.0;
  std::optional<std::string> norm;
  template <typename V>
  void Fields(V& v) {
    v("n_fft", n_fft);
    v("f_min", f_min);
    v("norm", norm);
  }
  void Validate() const {
    ETHEAD_CHECK(n_fft > 0, "config key 'n_fft' must be positive, got ", n_fft);
  }
};

struct Outer {
  std::string name = "default";
  bool center = true;
  std::vector<int64_t> dims = {1, 2};
  Inner mel;
  template <typename V>
  void Fields(V& v) {
    v("name", name);
    v("center", center);
    v("dims", dims);
    v("mel", mel);
  }
};

std::string ErrorOf(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Config, DefaultsRoundTrip) {
  Json j = ToJson(Outer{});
  EXPECT_EQ(j["mel"]["n_fft"], 512);
  EXPECT_TRUE(j["mel"]["norm"].is_null());
  EXPECT_EQ(j["dims"], Json({1, 2}));
  Outer o = FromJson<Outer>(j);
  EXPECT_EQ(ToJson(o), j);
}

TEST(Config, FileThenOverrides) {
  TempDir dir;
  io::WriteFileAtomic(dir / "c.json",
                      R"({"mel": {"n_fft": 1024, "norm": "slaney"}, // comments allowed
                          "name": "x"})");
  Outer o = ResolveConfig<Outer>(dir / "c.json",
                                 {"mel.f_min=20", "center=false", "dims=[3,4,5]", "name=plain"});
  EXPECT_EQ(o.mel.n_fft, 1024);
  EXPECT_EQ(o.mel.norm.value(), "slaney");
  EXPECT_DOUBLE_EQ(o.mel.f_min, 20.0);  // an integer is a valid number
  EXPECT_FALSE(o.center);
  EXPECT_EQ(o.dims, (std::vector<int64_t>{3, 4, 5}));
  EXPECT_EQ(o.name, "plain");  // bare word taken as a string
  o = ResolveConfig<Outer>("", {"mel.norm=null"});
  EXPECT_FALSE(o.mel.norm.has_value());
}

TEST(Config, UnknownKeyNamesKeyAndFile) {
  TempDir dir;
  io::WriteFileAtomic(dir / "c.json", R"({"mel": {"nfft": 1024}})");
  std::string msg = ErrorOf([&] { ResolveConfig<Outer>(dir / "c.json", {}); });
  EXPECT_NE(msg.find("unknown config key 'mel.nfft'"), std::string::npos) << msg;
  EXPECT_NE(msg.find("c.json"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"mel.hop=3"}); });
  EXPECT_NE(msg.find("unknown config key 'mel.hop'"), std::string::npos) << msg;
  msg = ErrorOf([&] { FromJson<Outer>(Json{{"bogus", 1}}); });
  EXPECT_NE(msg.find("unknown config key 'bogus'"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"novalue"}); });
  EXPECT_NE(msg.find("expected key.sub=value"), std::string::npos) << msg;
}

TEST(Config, WrongTypeNamesKeyAndValue) {
  TempDir dir;
  io::WriteFileAtomic(dir / "c.json", R"({"mel": {"n_fft": "big"}})");
  std::string msg = ErrorOf([&] { ResolveConfig<Outer>(dir / "c.json", {}); });
  EXPECT_NE(msg.find("config key 'mel.n_fft' expects integer, got string \"big\""),
            std::string::npos)
      << msg;
  EXPECT_NE(msg.find("c.json"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"mel.n_fft=2.5"}); });
  EXPECT_NE(msg.find("expects integer, got number 2.5"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"center=1"}); });
  EXPECT_NE(msg.find("'center' expects boolean"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"dims=[1,\"a\"]"}); });
  EXPECT_NE(msg.find("'dims[1]' expects integer"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"mel=3"}); });
  EXPECT_NE(msg.find("'mel' expects object"), std::string::npos) << msg;
}

TEST(Config, ValidationAndMalformedJson) {
  std::string msg = ErrorOf([&] { ResolveConfig<Outer>("", {"mel.n_fft=-4"}); });
  EXPECT_NE(msg.find("'n_fft' must be positive, got -4"), std::string::npos) << msg;
  TempDir dir;
  io::WriteFileAtomic(dir / "bad.json", "{\n  \"mel\": {\n    \"n_fft\": 12,,\n  }\n}");
  msg = ErrorOf([&] { ResolveConfig<Outer>(dir / "bad.json", {}); });
  EXPECT_NE(msg.find("bad.json"), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed JSON at line 3"), std::string::npos) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>(dir / "absent.json", {}); });
  EXPECT_NE(msg.find("cannot open JSON file"), std::string::npos) << msg;
  EXPECT_NE(msg.find("absent.json': No such file"), std::string::npos) << msg;
}

// 100000 levels, far past the documented limit of 64 (no real config nests
// more than 4). Unbounded, nlohmann's recursive serializer (and the message
// that quoted the value whole) overflowed the stack on such input.
TEST(Config, DeeplyNestedInputIsAnErrorNotACrash) {
  const size_t n = 100000;
  const std::string arrays(n, '[');
  std::string objects;
  for (size_t i = 0; i < n; ++i) objects += "{\"a\":";
  objects += "1" + std::string(n, '}');
  auto expect_depth_error = [](const std::string& msg, const std::string& origin) {
    EXPECT_NE(msg.find(origin), std::string::npos) << msg.substr(0, 500);
    EXPECT_NE(msg.find("deeper than 64 levels"), std::string::npos) << msg.substr(0, 500);
    EXPECT_LT(msg.size(), 1000u) << msg.substr(0, 500);
  };
  for (const std::string& text : {arrays, objects})
    expect_depth_error(ErrorOf([&] { ParseJson(text, "test input"); }), "test input");
  TempDir dir;
  io::WriteFileAtomic(dir / "deep.json", objects);
  expect_depth_error(ErrorOf([&] { LoadJsonFile(dir / "deep.json"); }), "deep.json");
  expect_depth_error(ErrorOf([&] { ResolveConfig<Outer>(dir / "deep.json", {}); }), "deep.json");
  expect_depth_error(ErrorOf([&] { ResolveConfig<Outer>("", {"dims=" + arrays}); }),
                     "--set 'dims=[[[");
  Json j = ToJson(Outer{});
  expect_depth_error(ErrorOf([&] { ApplyOverride(j, "mel=" + objects); }), "--set 'mel={");
  // Brackets inside strings and comments do not count; 64 levels still parse.
  EXPECT_NO_THROW(ParseJson("{\"s\": \"" + arrays + "\"} // " + arrays, "x"));
  EXPECT_NO_THROW(ParseJson(std::string(64, '[') + std::string(64, ']'), "x"));
  expect_depth_error(ErrorOf([&] { ParseJson(std::string(65, '[') + std::string(65, ']'), "x"); }),
                     "x: JSON nests");
}

TEST(Config, LongValuesInMessagesAreCut) {
  Json big = Json::array();
  for (int i = 0; i < 10000; ++i) big.push_back(i);
  std::string msg = ErrorOf([&] { ResolveConfig<Outer>("", {"mel=" + big.dump()}); });
  EXPECT_NE(msg.find("'mel' expects object, got array [0,1,2,3"), std::string::npos) << msg;
  EXPECT_NE(msg.find("..."), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 800u) << msg;
  TempDir dir;
  io::WriteFileAtomic(dir / "arr.json", big.dump());
  msg = ErrorOf([&] { ResolveConfig<Outer>(dir / "arr.json", {}); });
  EXPECT_NE(msg.find("must be an object, got array [0,1,2,3"), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 800u) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {std::string(5000, 'k') + "=1"}); });
  EXPECT_NE(msg.find("unknown config key 'kkkk"), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 1000u) << msg;
  msg = ErrorOf([&] { ResolveConfig<Outer>("", {"name=[\"" + std::string(5000, 'x') + "\"]"}); });
  EXPECT_NE(msg.find("'name' expects string, got array [\"xxx"), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 800u) << msg;
}

// Found by fuzz_config (fuzz/corpus/config/crash-set-invalid-utf8): a bare
// --set value that is not UTF-8 became a JSON string nlohmann cannot
// serialize, so the type error's message (and a run's config.json) threw
// nlohmann's type_error, not an ethead::Error.
TEST(Config, SetValueMustBeUtf8) {
  Json j = ToJson(Outer{});
  const std::string msg = ErrorOf([&] { ApplyOverride(j, "name=ab\x9b\x91"); });
  EXPECT_NE(msg.find("--set 'name=ab"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not valid UTF-8"), std::string::npos) << msg;
  EXPECT_EQ(j["name"], "default");
  ApplyOverride(j, "name=M\xc3\xbcller");  // UTF-8 words stay strings
  EXPECT_EQ(j["name"], "M\xc3\xbcller");
  EXPECT_EQ(FromJson<Outer>(j).name, "M\xc3\xbcller");
}

// Found by fuzz_checkpoint (fuzz/corpus/checkpoint/crash-number-overflow-1e3082):
// valid JSON syntax whose number is past double's range threw nlohmann's
// out_of_range out of ParseJson, naming no file.
TEST(Config, NumberPastDoubleRangeIsAnError) {
  const std::string msg = ErrorOf([&] { ParseJson("{\"step\": 1e3082}", "state.json"); });
  EXPECT_NE(msg.find("state.json: unreadable JSON"), std::string::npos) << msg;
  EXPECT_NE(msg.find("number overflow"), std::string::npos) << msg;
  EXPECT_EQ(ParseJson("{\"step\": 1e308}", "x")["step"].get<double>(), 1e308);
  // The same through --set (the fuzzer's finding in CI: '31e308').
  Json j = {{"a", 1.0}};
  const std::string set = ErrorOf([&] { ApplyOverride(j, "a=31e308"); });
  EXPECT_NE(set.find("--set 'a=31e308': unreadable JSON value"), std::string::npos) << set;
  EXPECT_NE(set.find("number overflow"), std::string::npos) << set;
}

}  // namespace
}  // namespace ethead
