// Sequence files and mesh export, read back by numpy and by a few lines of
// Python that parse OBJ and binary PLY (read_meshes.py), through the CLI.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/npy.h"

namespace ethead::flame {
namespace {

using ethead::testing::CommandResult;
using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

FlameSequence MakeSequence(int64_t T) {
  at::manual_seed(5);
  FlameSequence s;
  s.exp = at::randn({T, 50}) * 0.5;
  s.jaw = at::zeros({T, 3});
  s.jaw.select(1, 0).copy_(0.15 * (1 - at::cos(at::arange(T) * 0.7)));
  s.neck = at::randn({T, 3}) * 0.2;
  s.shape = at::randn({100});
  s.fps = 25;
  return s;
}

std::string ReadError(const io::TensorMap& m, const std::string& path) {
  io::WriteNpz(path, m);
  try {
    ReadFlameSequence(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(FlameSequence, RoundTripAndErrors) {
  TempDir tmp;
  const FlameSequence s = MakeSequence(6);
  WriteFlameSequence(tmp.Path("seq.npz"), s);
  const FlameSequence r = ReadFlameSequence(tmp.Path("seq.npz"));
  EXPECT_TRUE(at::equal(r.exp, s.exp));
  EXPECT_TRUE(at::equal(r.neck, s.neck));
  EXPECT_EQ(r.fps, 25);

  io::TensorMap good = io::ReadNpz(tmp.Path("seq.npz"));
  const std::string bad = tmp.Path("bad.npz");
  io::TensorMap m = good;
  m.erase("jaw");
  EXPECT_NE(ReadError(m, bad).find("jaw"), std::string::npos) << ReadError(m, bad);
  EXPECT_NE(ReadError(m, bad).find("bad.npz"), std::string::npos);
  m = good;
  m["exp"] = at::zeros({6, 49});
  EXPECT_NE(ReadError(m, bad).find("member 'exp' has shape [6, 49], expected [T,50]"),
            std::string::npos)
      << ReadError(m, bad);
  m = good;
  m["neck"] = at::zeros({5, 3});
  EXPECT_NE(ReadError(m, bad).find("member 'neck' has shape [5, 3], expected [6,3]"),
            std::string::npos)
      << ReadError(m, bad);
  m = good;
  m["fps"] = at::scalar_tensor(0.0, at::kDouble);
  EXPECT_NE(ReadError(m, bad).find("'fps' is 0"), std::string::npos) << ReadError(m, bad);
  m = good;
  m["shape"] = at::zeros({300});
  EXPECT_NE(ReadError(m, bad).find("member 'shape'"), std::string::npos) << ReadError(m, bad);
  m = good;
  m["jaw"] = good.at("jaw").clone();
  m["jaw"][2][1] = std::nan("");
  EXPECT_NE(ReadError(m, bad).find("NaN"), std::string::npos) << ReadError(m, bad);
}

TEST(FlameExport, CliWritesNpyObjPlyThatOthersRead) {
  TempDir tmp;
  WriteSyntheticFlame(tmp.path(), 0);
  const int64_t T = 4;
  const FlameSequence s = MakeSequence(T);
  WriteFlameSequence(tmp.Path("seq.npz"), s);
  const FlameModel model = FlameModel::Load(tmp.Path("model.npz"));
  const at::Tensor posed = SequenceVertices(model, s, false);
  const at::Tensor zero = SequenceVertices(model, s, true);
  ASSERT_EQ(posed.sizes(), (at::IntArrayRef{T, 5023, 3}));
  EXPECT_GT((posed - zero).abs().max().item<double>(), 0.005);  // the neck rotation mattered

  const std::string cli = std::string(ETHEAD_CLI) + " export --flame " + tmp.Path("model.npz") +
                          " --input " + tmp.Path("seq.npz") + " --quiet";
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --output " + tmp.Path("v.npy"))));
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --zero-pose --output " + tmp.Path("z.npy"))));
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --output " + tmp.Path("objs"))));
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --format ply --output " + tmp.Path("plys"))));
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --chunk 3 --output " + tmp.Path("v.pc2"))));
  // Streamed in chunks of 3 frames (two chunks for T = 4): every frame as skinned at once.
  ASSERT_TRUE(Succeeded(RunCommand(cli + " --chunk 3 --output " + tmp.Path("c.npy"))));
  EXPECT_ALLCLOSE(io::ReadNpy(tmp.Path("c.npy")).to(at::kDouble), posed.to(at::kDouble), 1e-6,
                  1e-6);

  auto read = [&](const std::string& what) {
    const CommandResult r = RunPython("flame/read_meshes.py", tmp.Path(what));
    EXPECT_TRUE(Succeeded(r));
    return nlohmann::json::parse(r.output);
  };
  auto vec_of = [](const nlohmann::json& j) {
    std::vector<double> flat;
    for (const auto& row : j["frame0"])
      for (double x : row) flat.push_back(x);
    return at::tensor(flat, at::kDouble).reshape({-1, 3});
  };
  const nlohmann::json npy = read("v.npy");
  EXPECT_EQ(npy["frames"], T);
  EXPECT_EQ(npy["vertices"], 5023);
  EXPECT_EQ(npy["dtype"], "float32");
  // rtol 0 for the .npy, which holds the float32 values themselves.
  EXPECT_ALLCLOSE(vec_of(npy), posed[0], 1e-7, 0.0);
  // The point cache holds every frame's float32 vertices (two chunks here).
  const nlohmann::json pc2 = read("v.pc2");
  EXPECT_EQ(pc2["frames"], T);
  EXPECT_EQ(pc2["vertices"], 5023);
  EXPECT_EQ(pc2["version"], 1);
  EXPECT_EQ(pc2["start_frame"], 0.0);
  EXPECT_EQ(pc2["sample_rate"], 1.0);
  EXPECT_ALLCLOSE(vec_of(pc2), posed[0], 1e-7, 0.0);
  nlohmann::json last = pc2;
  last["frame0"] = pc2["frame_last"];
  EXPECT_ALLCLOSE(vec_of(last), posed[T - 1], 1e-7, 0.0);
  const nlohmann::json z = read("z.npy");
  EXPECT_ALLCLOSE(vec_of(z), zero[0], 1e-7, 0.0);
  for (const char* folder : {"objs", "plys"}) {
    const nlohmann::json j = read(folder);
    EXPECT_EQ(j["frames"], T) << folder;
    EXPECT_EQ(j["vertices"], 5023) << folder;
    EXPECT_EQ(j["faces"], 9976) << folder;
    EXPECT_TRUE(j["all_vertex_counts_equal"].get<bool>()) << folder;
    EXPECT_EQ(j["min_face_index"], 0) << folder;
    EXPECT_EQ(j["max_face_index"], 5022) << folder;
    // OBJ writes %.7g: 7 significant digits, a relative error <= 5e-7.
    EXPECT_ALLCLOSE(vec_of(j), posed[0], 1e-6, 5e-7) << folder;
  }

  // Errors reach the user with the file named.
  CommandResult r =
      RunCommand(std::string(ETHEAD_CLI) + " export --flame " + tmp.Path("nope.npz") + " --input " +
                 tmp.Path("seq.npz") + " --output " + tmp.Path("x.npy"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("nope.npz"), std::string::npos) << r.output;
  r = RunCommand(cli + " --format npy --output " + tmp.Path("folder"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find(".npy"), std::string::npos) << r.output;
  r = RunCommand(cli + " --format pc2 --output " + tmp.Path("v.mdd"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--format pc2 needs an --output ending in .pc2"), std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace ethead::flame
