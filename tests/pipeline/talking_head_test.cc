// The inference facade on a briefly trained tiny model: lengths, batching,
// resampling, and the errors a user meets.
#include "ethead/pipeline/talking_head.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/test_util.h"
#include "common/tiny_run_config.h"
#include "ethead/audio/decode.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/npy.h"
#include "ethead/pipeline/file_batches.h"
#include "ethead/train/trainer.h"

namespace ethead::pipeline {
namespace {

using ethead::testing::Succeeded;
using ethead::testing::TempDir;

class PipelineTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    ethead::testing::MakeTinyPipelineRun(*dir_);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static InferenceOptions Ddim() {
    InferenceOptions o;
    o.device = "cpu";
    o.sampler.kind = "ddim";
    o.sampler.sampling_steps = 4;
    return o;
  }
  static std::vector<float> Tone(double seconds, double rate) {
    std::vector<float> x(static_cast<size_t>(std::llround(seconds * rate)));
    for (size_t i = 0; i < x.size(); ++i)
      x[i] = 0.3f * static_cast<float>(std::sin(2 * M_PI * 180.0 * i / rate) *
                                       (0.6 + 0.4 * std::sin(2 * M_PI * 3.0 * i / rate)));
    return x;
  }
  static TempDir* dir_;
};
TempDir* PipelineTest::dir_ = nullptr;

// The batches of a folder shared out over processes: batch b is process b mod
// world's, together every file once, in order, and each batch as one process
// makes it (written from the rule, not from the function's earlier output).
TEST(ShardBatches, EveryFileOnceInTheBatchesOfOneProcess) {
  const std::vector<FileBatch> one = ShardBatches(10, 3);
  ASSERT_EQ(one.size(), 4u);
  EXPECT_EQ(one[3].begin, 9u);
  EXPECT_EQ(one[3].end, 10u);
  for (int64_t world : {2, 3, 5}) {
    std::vector<int> seen(10, 0);
    int64_t files = 0;
    for (int64_t rank = 0; rank < world; ++rank) {
      const std::vector<FileBatch> mine = ShardBatches(10, 3, rank, world);
      files += FilesIn(mine);
      for (const FileBatch& b : mine) {
        const size_t index = b.begin / 3;
        EXPECT_EQ(static_cast<int64_t>(index) % world, rank);
        EXPECT_EQ(b.begin, one[index].begin);
        EXPECT_EQ(b.end, one[index].end);
        for (size_t j = b.begin; j < b.end; ++j) ++seen[j];
      }
    }
    EXPECT_EQ(files, 10) << "world " << world;
    for (int n : seen) EXPECT_EQ(n, 1) << "world " << world;
  }
  EXPECT_TRUE(ShardBatches(0, 4).empty());
  EXPECT_THROW(ShardBatches(4, 0), Error);
  EXPECT_THROW(ShardBatches(4, 2, 2, 2), Error);
}

TEST_F(PipelineTest, LengthsAreRoundDurationTimesFps) {
  TalkingHead head(dir_->Path("run"), Ddim());
  for (double s : {0.03, 0.5, 1.279, 1.3, 2.0, 3.7}) {
    const auto x = Tone(s, 16000);
    const auto r = head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000);
    const int64_t expected = static_cast<int64_t>(std::floor(x.size() / 16000.0 * 25 + 0.5));
    EXPECT_EQ(r.sequence.frames(), expected) << s << " s";
    EXPECT_EQ(r.sequence.jaw.size(0), expected);
    EXPECT_EQ(r.sequence.neck.sizes(), (std::vector<int64_t>{expected, 3}));
    EXPECT_TRUE(at::isfinite(r.sequence.exp).all().item<bool>());
  }
  // Other sample rates are resampled to 16 kHz first.
  const auto x = Tone(2.0, 44100);
  EXPECT_EQ(head.Generate(x.data(), static_cast<int64_t>(x.size()), 44100).sequence.frames(), 50);
}

TEST_F(PipelineTest, BatchedEqualsOneByOneWithDdim) {
  InferenceOptions o = Ddim();
  o.batch = 3;
  TalkingHead batched(dir_->Path("run"), o);
  std::vector<Utterance> utts;
  for (double s : {1.1, 2.9, 0.7, 2.0}) utts.push_back({Tone(s, 16000), {}});
  const auto many = batched.GenerateBatch(utts);
  ASSERT_EQ(many.size(), utts.size());
  for (size_t i = 0; i < utts.size(); ++i) {
    // Utterance i of a call uses seed + i: the single call gets that seed.
    InferenceOptions oi = Ddim();
    oi.seed = i;
    TalkingHead single(dir_->Path("run"), oi);
    const auto r = single.GenerateBatch({utts[i]}).front();
    EXPECT_TRUE(at::allclose(r.sequence.exp, many[i].sequence.exp, 1e-4, 1e-5)) << i;
    EXPECT_TRUE(at::allclose(r.sequence.neck, many[i].sequence.neck, 1e-4, 1e-5)) << i;
  }
}

// Features of two utterances (40 and 29 frames, padded to 40) for the sampler tests.
diffusion::SpeechFeatures RandomSpeech(const model::TalkingHeadConfig& cfg, const c10::Device& d) {
  auto gen = at::detail::createCPUGenerator(5);
  diffusion::SpeechFeatures sp;
  sp.content = at::randn({2, 40, cfg.face.content_dim}, gen).to(d);
  sp.emotion = at::randn({2, 40, cfg.face.emotion_dim}, gen).to(d);
  sp.shape = (at::randn({2, flame::kNumShape}, gen) * 0.5).to(d);
  sp.lengths = at::tensor(std::vector<int64_t>{40, 29}, at::kLong);
  return sp;
}

double MaxDiffOnRealFrames(const diffusion::GeneratedMotion& a, const diffusion::GeneratedMotion& b,
                           const at::Tensor& lengths) {
  double worst = 0;
  for (int64_t i = 0; i < lengths.size(0); ++i) {
    const int64_t t = lengths[i].item<int64_t>();
    for (auto [x, y] : {std::pair{a.face, b.face}, std::pair{a.head, b.head}}) {
      const at::Tensor d =
          (x[i].narrow(0, 0, t).cpu().to(at::kFloat) - y[i].narrow(0, 0, t).cpu().to(at::kFloat))
              .abs()
              .max();
      worst = std::max(worst, d.item<double>());
    }
  }
  return worst;
}

// The C++ sampler against bench/eager_reference.py: the same network
// written with PyTorch's own modules, the sampler coefficients computed from
// their formulas, the same noise draws. DDPM over all 500 steps (per-step
// noise) and DDIM with per-row seeds, on two utterances of different lengths;
// DDIM once more with the offset blend at window borders.
void CheckAgainstEagerReference(const std::string& run, const std::string& device) {
  const c10::Device d(device);
  const std::string ck = io::ResolveCheckpoint(run);
  auto model = model::TalkingHeadModel::Load(ck, d);
  const auto sp = RandomSpeech(model.config(), d);
  struct Case {
    std::string sampler;
    int64_t steps, border_blend;
    std::vector<uint64_t> row_seeds;
    std::string flags;
  };
  for (const Case& c :
       {Case{"ddpm", 0, 0, {}, "--sampler ddpm --seed 3"},
        Case{"ddim", 10, 0, {11, 12}, "--sampler ddim --steps 10 --seed 3 --row-seeds 11,12"},
        Case{"ddim",
             10,
             3,
             {11, 12},
             "--sampler ddim --steps 10 --seed 3 --row-seeds 11,12 "
             "--border-blend 3"}}) {
    diffusion::SamplerConfig s;
    s.kind = c.sampler;
    s.sampling_steps = c.steps;
    s.border_blend = c.border_blend;
    diffusion::SampleOptions so;
    so.seed = 3;
    so.row_seeds = c.row_seeds;
    diffusion::GeneratedMotion out;
    {
      c10::InferenceMode guard;
      out = model.generator()->Sample(sp, s, so);
      if (c.border_blend > 0) {  // the blend case is not the plain one again
        diffusion::SamplerConfig plain = s;
        plain.border_blend = 0;
        const auto p = model.generator()->Sample(sp, plain, so);
        const int64_t tw = model.config().window;
        EXPECT_GT((p.face.narrow(1, tw, 1) - out.face.narrow(1, tw, 1)).abs().max().item<double>(),
                  1e-4);
      }
    }
    TempDir dir;
    io::WriteNpz(dir.Path("case.npz"), {{"content", sp.content.cpu()},
                                        {"emotion", sp.emotion.cpu()},
                                        {"shape", sp.shape.cpu()},
                                        {"lengths", sp.lengths},
                                        {"face", out.face.cpu()},
                                        {"head", out.head.cpu()}});
    const ethead::testing::CommandResult r = ethead::testing::RunCommand(
        std::string(ETHEAD_PYTHON) + " " + ethead::testing::SourcePath("bench/eager_reference.py") +
        " check " + ck + " " + dir.Path("case.npz") + " --device " + device + " " + c.flags);
    EXPECT_TRUE(Succeeded(r)) << c.sampler << " on " << device;
    std::printf("%s", r.output.c_str());
  }
}

TEST_F(PipelineTest, GeneratorMatchesEagerPyTorchReference) {
  CheckAgainstEagerReference(dir_->Path("run"), "cpu");
}

TEST_F(PipelineTest, CudaGeneratorMatchesEagerPyTorchReference) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  CheckAgainstEagerReference(dir_->Path("run"), "cuda");
}

// A captured CUDA graph replays the same kernels as the eager loop: the same
// result in fp32 and with the bf16 networks, for DDPM (noise drawn between
// replays) and DDIM; and a second call reuses the captured graphs.
TEST_F(PipelineTest, CudaGraphsEqualTheEagerLoop) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  const c10::Device d("cuda");
  auto model = model::TalkingHeadModel::Load(io::ResolveCheckpoint(dir_->Path("run")), d);
  const auto sp = RandomSpeech(model.config(), d);
  c10::InferenceMode guard;
  for (bool bf16 : {false, true}) {
    for (const char* kind : {"ddpm", "ddim"}) {
      diffusion::SamplerConfig s;
      s.kind = kind;
      s.sampling_steps = s.kind == "ddim" ? 10 : 0;
      diffusion::SampleOptions graphs, eager;
      graphs.seed = eager.seed = 9;
      graphs.bf16 = eager.bf16 = bf16;
      eager.cuda_graphs = false;
      diffusion::SampleOptions serial = graphs;  // head w, then face w + 1
      serial.overlap_windows = false;
      const auto a = model.generator()->Sample(sp, s, graphs);
      const auto b = model.generator()->Sample(sp, s, eager);
      const auto again = model.generator()->Sample(sp, s, graphs);
      // Two streams at once change nothing: the same kernels on the same noise.
      EXPECT_EQ(MaxDiffOnRealFrames(a, model.generator()->Sample(sp, s, serial), sp.lengths), 0.0)
          << kind << (bf16 ? " bf16" : "");
      // The same network either way (in bf16, the same bf16 copy): measured 0.
      const double diff = MaxDiffOnRealFrames(a, b, sp.lengths);
      EXPECT_LE(diff, 1e-5) << kind << (bf16 ? " bf16" : "");
      EXPECT_EQ(MaxDiffOnRealFrames(a, again, sp.lengths), 0.0) << kind;
      std::printf("graphs vs eager, %s%s: max diff %.3g\n", kind, bf16 ? " bf16" : "", diff);
    }
  }
  // Weights changed in place after the capture (as an optimizer steps between
  // validations) reach the graphs, the bf16 copy's included.
  diffusion::SamplerConfig s;
  s.kind = "ddim";
  s.sampling_steps = 10;
  diffusion::SampleOptions graphs, eager;
  eager.cuda_graphs = false;
  for (bool bf16 : {false, true}) {
    graphs.bf16 = eager.bf16 = bf16;
    const auto before = model.generator()->Sample(sp, s, graphs);
    for (auto& p : model.generator()->parameters()) p.mul_(1.05);
    const auto a = model.generator()->Sample(sp, s, graphs);
    const auto b = model.generator()->Sample(sp, s, eager);
    EXPECT_GT(MaxDiffOnRealFrames(a, before, sp.lengths), 1e-3) << (bf16 ? "bf16" : "fp32");
    const double diff = MaxDiffOnRealFrames(a, b, sp.lengths);
    EXPECT_LE(diff, 1e-5) << (bf16 ? "bf16" : "fp32");
    std::printf("graphs vs eager after an in-place change%s: max diff %.3g\n", bf16 ? ", bf16" : "",
                diff);
  }
}

// The same seed and noise (drawn on the host) on the CPU and on CUDA: the
// FLAME parameters agree within the tolerance docs/performance.md states.
TEST_F(PipelineTest, CpuAndCudaAgree) {
  if (!CudaAvailable()) GTEST_SKIP() << "no CUDA device";
  std::vector<Utterance> utts;
  for (double s : {1.1, 2.9}) utts.push_back({Tone(s, 16000), {}});
  for (const char* kind : {"ddpm", "ddim"}) {
    InferenceOptions o = Ddim();
    o.sampler.kind = kind;
    o.sampler.sampling_steps = o.sampler.kind == "ddim" ? 25 : 0;
    o.execution.host_noise = true;
    o.batch = 2;
    TalkingHead cpu(dir_->Path("run"), o);
    o.device = "cuda";
    TalkingHead cuda(dir_->Path("run"), o);
    const auto a = cpu.GenerateBatch(utts), b = cuda.GenerateBatch(utts);
    for (size_t i = 0; i < utts.size(); ++i) {
      const double de = (a[i].sequence.exp - b[i].sequence.exp).abs().max().item<double>();
      const double dj = (a[i].sequence.jaw - b[i].sequence.jaw).abs().max().item<double>();
      const double dn = (a[i].sequence.neck - b[i].sequence.neck).abs().max().item<double>();
      std::printf("cpu vs cuda, %s, utterance %zu: exp %.3g, jaw %.3g rad, neck %.3g rad\n", kind,
                  i, de, dj, dn);
      EXPECT_LE(de, 1e-3) << kind;
      EXPECT_LE(dj, 1e-4) << kind;
      EXPECT_LE(dn, 1e-4) << kind;
    }
  }
}

TEST_F(PipelineTest, VerticesAndShapeFollowTheOptions) {
  InferenceOptions o = Ddim();
  o.vertices = true;
  TalkingHead head(dir_->Path("run"), o);
  const auto x = Tone(1.0, 16000);
  const at::Tensor shape = at::full({100}, 0.5);
  const auto r = head.Generate(x.data(), static_cast<int64_t>(x.size()), 16000, shape);
  EXPECT_EQ(r.vertices.sizes(), (std::vector<int64_t>{25, 5023, 3}));
  EXPECT_TRUE(at::equal(r.sequence.shape, shape));
}

TEST_F(PipelineTest, ErrorsNameTheProblem) {
  auto message = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("nope"), Ddim()); }).find("does not exist"),
            std::string::npos);
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("data"), Ddim()); }).find("checkpoint"),
            std::string::npos);
  // A checkpoint whose config.json no longer matches its weights.
  const std::string ck = io::ResolveCheckpoint(dir_->Path("run"));
  TempDir other;
  std::filesystem::copy(ck, other.Path("ck"), std::filesystem::copy_options::recursive);
  Json j = LoadJsonFile(other.Path("ck/config.json"));
  j["model"]["face"]["width"] = 48;
  j["model"]["head"]["width"] = 48;
  std::ofstream(other.Path("ck/config.json")) << j.dump();
  EXPECT_NE(message([&] { TalkingHead(other.Path("ck"), Ddim()); }).find("shape mismatches"),
            std::string::npos);
  TalkingHead head(dir_->Path("run"), Ddim());
  const std::vector<float> tiny(100, 0.1f);
  EXPECT_NE(message([&] { head.Generate(tiny.data(), 100, 16000); }).find("too short"),
            std::string::npos);
  EXPECT_NE(message([&] { head.GenerateFile(dir_->Path("missing.wav")); }).find("missing.wav"),
            std::string::npos);
  InferenceOptions bad = Ddim();
  bad.batch = 0;
  EXPECT_NE(message([&] { TalkingHead(dir_->Path("run"), bad); }).find("batch"), std::string::npos);
}

}  // namespace
}  // namespace ethead::pipeline
