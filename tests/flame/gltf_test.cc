// glTF 2.0 export (docs/gltf.md) through the CLI: the file's animated mesh,
// evaluated by an independent reader written from the glTF specification
// (gltf_reader.py, numpy), equals `ethead export --format obj` frame by frame;
// the Khronos glTF validator (npm gltf-validator) finds no error; bad inputs
// of export and view are clear errors.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/gltf_export.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"

namespace ethead::flame {
namespace {

using ethead::testing::CommandResult;
using ethead::testing::HaveProgram;
using ethead::testing::LastJsonLine;
using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kCli = ETHEAD_CLI;

// A moving sequence: the jaw opens and closes, the head turns and nods by up
// to 0.4 rad, the expression changes every frame.
FlameSequence MovingSequence(int64_t T) {
  at::manual_seed(11);
  FlameSequence s;
  const at::Tensor t = at::arange(T, at::kFloat);
  s.exp = at::randn({T, 50}) * 0.8;
  s.jaw = at::zeros({T, 3});
  s.jaw.select(1, 0).copy_(0.2 * (1 - at::cos(t * 0.5)));
  s.jaw.select(1, 1).copy_(0.05 * at::sin(t * 0.3));
  s.neck =
      at::stack({0.3 * at::sin(t * 0.21), 0.4 * at::sin(t * 0.13 + 1), 0.1 * at::cos(t * 0.4)}, 1);
  s.shape = at::randn({100}) * 1.5;
  s.fps = 25;
  return s;
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

class GltfExport : public ::testing::Test {
 protected:
  // One model and sequence for the suite (writing the model takes seconds).
  static void SetUpTestSuite() {
    shared_ = new TempDir();
    WriteSyntheticFlame(shared_->path(), 3);
    WriteFlameSequence(*shared_ / "seq.npz", MovingSequence(30));
  }
  static void TearDownTestSuite() {
    delete shared_;
    shared_ = nullptr;
  }
  void SetUp() override {
    model_ = *shared_ / "model.npz";
    seq_ = *shared_ / "seq.npz";
  }
  CommandResult Export(const std::string& output, const std::string& extra = "") {
    return RunCommand(kCli + " export --flame " + Quote(model_) + " --input " + Quote(seq_) +
                      " --output " + Quote(output) + " " + extra);
  }
  static TempDir* shared_;
  TempDir tmp_;
  std::string model_, seq_;
};
TempDir* GltfExport::shared_ = nullptr;

TEST_F(GltfExport, AnimatedVerticesEqualObjExportAtEveryCheckedFrame) {
  ASSERT_TRUE(Succeeded(Export(tmp_ / "anim.glb")));
  ASSERT_TRUE(Succeeded(Export(tmp_ / "anim.gltf")));
  ASSERT_TRUE(Succeeded(Export(tmp_ / "objs", "--format obj")));
  for (const char* file : {"anim.glb", "anim.gltf"}) {
    const CommandResult r =
        RunPython("flame/gltf_reader.py",
                  Quote(tmp_ / file) + " " + Quote(tmp_ / "objs") + " 0 1 7 13 22 29");
    ASSERT_TRUE(Succeeded(r));
    const nlohmann::json j = LastJsonLine(r.output);
    EXPECT_EQ(j["frames"], 30);
    EXPECT_EQ(j["morph_targets"], kGltfMorphTargets);
    for (const auto& [k, f] : j["per_frame"].items()) {
      SCOPED_TRACE(std::string(file) + " frame " + k);
      EXPECT_LT(f["max_error_m"].get<double>(), 1e-5);
      // What makes it exact matters: without the pose-corrective targets or
      // the joint translation channels the frame is off (not at rest frames).
      if (k != "0") {
        EXPECT_GT(f["without_pose_targets_m"].get<double>(), 1e-4);
      }
      EXPECT_GT(f["without_translations_m"].get<double>(), 1e-5);
      if (k != "29") {
        EXPECT_GT(f["midway_m"].get<double>(), 1e-4);  // the reader's time matters too
      }
    }
  }
}

TEST_F(GltfExport, GlbContainerIsWellFormed) {
  const FlameModel model = FlameModel::Load(model_);
  const FlameSequence seq = ReadFlameSequence(seq_);
  GltfStats st;
  const std::string glb = GltfBytes(model, seq, GltfFormat::kGlb, false, "test", &st);
  EXPECT_NO_THROW(CheckGlb(glb, "test"));
  EXPECT_EQ(st.bytes, static_cast<int64_t>(glb.size()));
  EXPECT_EQ(st.vertices_over_four, 0);  // the synthetic model has at most 3 weights a vertex
  uint32_t json_len, bin_len;
  std::memcpy(&json_len, glb.data() + 12, 4);
  std::memcpy(&bin_len, glb.data() + 20 + json_len, 4);
  EXPECT_EQ(json_len % 4, 0u);
  EXPECT_EQ(bin_len % 4, 0u);
  EXPECT_EQ(20 + json_len + 8 + bin_len, glb.size());
  EXPECT_EQ(glb.compare(24 + json_len, 4, std::string("BIN\0", 4)), 0);
  const nlohmann::json doc = nlohmann::json::parse(glb.substr(20, json_len));
  EXPECT_EQ(doc["skins"][0]["joints"].size(), 5u);
  EXPECT_EQ(doc["meshes"][0]["primitives"][0]["targets"].size(),
            static_cast<size_t>(kGltfMorphTargets));
  // Every animated morph weight lies in [0, 1] (what Blender, Unity and Unreal
  // take as a weight's range), read from the BIN chunk as the accessor says.
  {
    const auto& acc = doc["accessors"][doc["animations"][0]["samplers"][0]["output"].get<int>()];
    const auto& view = doc["bufferViews"][acc["bufferView"].get<int>()];
    const size_t at = 28 + json_len + view.value("byteOffset", 0) + acc.value("byteOffset", 0);
    const size_t n = acc["count"].get<size_t>();
    ASSERT_EQ(n, 30u * kGltfMorphTargets);
    std::vector<float> w(n);
    std::memcpy(w.data(), glb.data() + at, n * 4);
    float lo = 1, hi = 0;
    for (float x : w) lo = std::min(lo, x), hi = std::max(hi, x);
    EXPECT_GE(lo, 0.0f);
    EXPECT_LE(hi, 1.0f);
    EXPECT_EQ(hi, 1.0f);  // each direction's largest |coefficient| is its scale
  }
  EXPECT_EQ(doc["animations"][0]["channels"].size(), 11u);  // weights + 5 x (rotation, translation)
  EXPECT_EQ(doc["accessors"][doc["animations"][0]["samplers"][0]["input"].get<int>()]["max"][0],
            static_cast<float>(29.0 / 25.0));
  // Structural errors name the file.
  std::string bad = glb;
  bad[0] = 'x';
  EXPECT_THROW(CheckGlb(bad, "x.glb"), Error);
  EXPECT_THROW(CheckGlb(glb.substr(0, glb.size() - 4), "x.glb"), Error);
  // A non-finite value is refused before anything is written.
  FlameSequence nan = seq;
  nan.jaw = seq.jaw.clone();
  nan.jaw[3][0] = std::nanf("");
  try {
    GltfBytes(model, nan, GltfFormat::kGlb, false, "nan.npz");
    ADD_FAILURE() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("nan.npz: 'jaw' holds a non-finite value"),
              std::string::npos)
        << e.what();
  }
}

TEST_F(GltfExport, KhronosValidatorReportsNoError) {
  if (!HaveProgram("node"))
    GTEST_SKIP() << "node missing (Debian package nodejs; scripts/setup.sh)";
  const std::string validator = SourcePath("tools/web/validate.js");
  ASSERT_TRUE(std::filesystem::exists(SourcePath("tools/web/node_modules/gltf-validator")))
      << "gltf-validator is not installed: run scripts/setup.sh (npm ci in tools/web)";
  ASSERT_TRUE(Succeeded(Export(tmp_ / "anim.glb")));
  ASSERT_TRUE(Succeeded(Export(tmp_ / "anim.gltf")));
  for (const char* file : {"anim.glb", "anim.gltf"}) {
    const CommandResult r = RunCommand("node " + Quote(validator) + " " + Quote(tmp_ / file));
    EXPECT_TRUE(Succeeded(r));
    const nlohmann::json j = LastJsonLine(r.output);
    EXPECT_EQ(j["errors"], 0) << j.dump(1);
    EXPECT_EQ(j["warnings"], 0) << j.dump(1);
    EXPECT_EQ(j["info"]["animationCount"], 1) << j.dump(1);
    EXPECT_EQ(j["info"]["hasMorphTargets"], true);
    EXPECT_EQ(j["info"]["hasSkins"], true);
    EXPECT_EQ(j["info"]["maxInfluences"], 4);
    std::printf("%s: %s\n", file, r.output.c_str());
  }
  // The validator can fail: a document whose accessor lies beyond its buffer.
  std::string gltf = io::ReadFile(tmp_ / "anim.gltf");
  nlohmann::json doc = nlohmann::json::parse(gltf);
  doc["accessors"][1]["count"] = 6000;
  io::WriteFileAtomic(tmp_ / "broken.gltf", doc.dump());
  const CommandResult broken =
      RunCommand("node " + Quote(validator) + " " + Quote(tmp_ / "broken.gltf"));
  EXPECT_EQ(broken.exit_code, 1) << broken.output;
  EXPECT_GT(LastJsonLine(broken.output)["errors"].get<int>(), 0);
}

TEST_F(GltfExport, BadInputsAreClearErrors) {
  auto expect_error = [](const CommandResult& r, const std::string& text) {
    EXPECT_NE(r.exit_code, 0) << r.command;
    EXPECT_NE(r.output.find(text), std::string::npos) << r.command << "\n" << r.output;
  };
  expect_error(Export(tmp_ / "a.fbx", "--format fbx"),
               "unknown --format 'fbx' (expected npy, obj, ply, pc2, gltf or glb)");
  expect_error(Export(tmp_ / "a.glb", "--format gltf"),
               "--format gltf needs an --output ending in .gltf");
  // A sequence with NaN.
  io::TensorMap m = io::ReadNpz(seq_);
  m["exp"][4][7] = std::nanf("");
  io::WriteNpz(tmp_ / "nan.npz", m);
  expect_error(RunCommand(kCli + " export --flame " + Quote(model_) + " --input " +
                          Quote(tmp_ / "nan.npz") + " --output " + Quote(tmp_ / "nan.glb")),
               "nan.npz");
  EXPECT_FALSE(std::filesystem::exists(tmp_ / "nan.glb"));
  // An output that is the input (through a link).
  std::filesystem::create_symlink(seq_, tmp_ / "alias.glb");
  expect_error(Export(tmp_ / "alias.glb"), "alias.glb");
  EXPECT_TRUE(std::filesystem::is_symlink(tmp_ / "alias.glb"));
  ReadFlameSequence(seq_);  // untouched

  // ethead view: a .glb that is not one, an output that aliases the input.
  io::WriteFileAtomic(tmp_ / "fake.glb", "this is not a binary glTF file at all");
  const std::string view = kCli + " view ";
  expect_error(RunCommand(view + Quote(tmp_ / "fake.glb") + " --output " + Quote(tmp_ / "v.html")),
               "fake.glb: not a GLB file");
  expect_error(RunCommand(view + Quote(seq_) + " --output " + Quote(tmp_ / "v.html")),
               "--flame model.npz is needed");
  expect_error(RunCommand(view + Quote(tmp_ / "nan.npz") + " --flame " + Quote(model_) +
                          " --output " + Quote(tmp_ / "v.html")),
               "nan.npz");
  std::filesystem::create_symlink(seq_, tmp_ / "alias.html");
  expect_error(RunCommand(view + Quote(seq_) + " --flame " + Quote(model_) + " --output " +
                          Quote(tmp_ / "alias.html")),
               "alias.html");
  expect_error(RunCommand(view + Quote(seq_) + " --flame " + Quote(model_) + " --audio " +
                          Quote(model_) + " --output " + Quote(tmp_ / "v.html")),
               "is not a WAV file");
  EXPECT_FALSE(std::filesystem::exists(tmp_ / "v.html"));
}

}  // namespace
}  // namespace ethead::flame
