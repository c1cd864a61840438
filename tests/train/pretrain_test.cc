// `ethead pretrain` end to end on the tiny configuration: synthetic-corpus
// videos rendered as `ethead synth --video` renders them (64 px) -> `ethead
// prep av` -> pre-training. The losses fall, the teacher does not collapse,
// a run killed with -9 and resumed ends with the same weights, optimiser and
// generator states bit for bit as an uninterrupted run. `ethead export-encoder`
// then writes the teacher's tensors (not the student's), and `ethead embed
// --model mase` gives what the library's SpeechEncoder gives.
#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "common/data_parallel.h"
#include "common/test_util.h"
#include "ethead/audio/write.h"
#include "ethead/core/config.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/io/npy.h"
#include "ethead/io/safetensors.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/model/speech_features.h"
#include "ethead/render/preview.h"
#include "ethead/synth/synthetic_corpus.h"

namespace ethead::train {
namespace {

namespace fs = std::filesystem;
using ethead::testing::JoinArgs;
using ethead::testing::KillWhen;
using ethead::testing::LogRecords;
using ethead::testing::MeanOf;
using ethead::testing::RunCommand;
using ethead::testing::SourcePath;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kCli = ETHEAD_CLI;

// Eight clips of `ethead synth --speakers 1 --sentences 2 --video
// --video-size 64`: every emotion once (normal intensity, statement 01,
// repetition 01), rendered as tools/synth.cc renders them (the whole
// 60-clip corpus would take minutes on llvmpipe).
void BuildCache(const TempDir& root) {
  synth::SyntheticCorpusConfig config;
  config.speakers = 1;
  config.sentences = 2;
  std::vector<synth::ClipSpec> specs;
  for (const synth::ClipSpec& s : synth::PlanCorpus(config))
    if (s.intensity == 1 && s.statement == 1 && s.repetition == 1) specs.push_back(s);
  ASSERT_EQ(specs.size(), 8u);
  const std::vector<synth::SyntheticClip> clips = synth::GenerateClips(specs, 0, 2);
  const flame::FlameModel model =
      flame::FlameModel::FromArrays(flame::MakeSyntheticFlame(0).model, "synthetic FLAME");
  io::MakeDirs(root / "videos");
  for (const synth::SyntheticClip& c : clips) {
    const std::string wav = root / ("videos/" + c.spec.name + ".wav");
    audio::WriteWav16(wav, c.audio, synth::kCorpusSampleRate);
    render::PreviewOptions opts;
    opts.size = 64;
    opts.fps = c.motion.fps;
    opts.audio = wav;
    opts.occlusion_reference = model.v_template();
    render::WritePreviewVideo(root / ("videos/" + c.spec.name + ".mp4"),
                              flame::SequenceVertices(model, c.motion, false), model.faces(), opts);
  }
  ASSERT_TRUE(Succeeded(RunCommand(kCli + " prep av --input " + (root / "videos") + " --output " +
                                   (root / "cache") + " --face-size 32 --quiet")));
}

constexpr int64_t kSteps = 60;

std::vector<std::string> PretrainArgs(const TempDir& root, const std::string& run, bool resume) {
  std::vector<std::string> a = {kCli,       "pretrain", "--data", root / "cache",
                                "--output", root / run, "--quiet"};
  if (resume) {
    a.push_back("--resume");
  } else {
    for (const char* s :
         {"train.device=cpu", "train.batch=8", "train.log_every=1", "train.checkpoint_every=10",
          "train.keep_checkpoints=2", "train.optimizer.warmup_steps=10"})
      a.insert(a.end(), {"--set", s});
    a.insert(a.end(), {"--set", "train.steps=" + std::to_string(kSteps), "--config",
                       SourcePath("configs/mase_tiny.json")});
  }
  return a;
}

// One TEST: ctest runs each TEST in a process of its own, and the cache is
// built once.
TEST(PretrainTest, TinyRunLearnsAndResumesBitForBit) {
  TempDir root;
  BuildCache(root);
  if (HasFatalFailure()) return;

  // 1. An uninterrupted run.
  ASSERT_TRUE(Succeeded(RunCommand(JoinArgs(PretrainArgs(root, "a", false)))));
  const std::vector<Json> log = LogRecords(root / "a/log.jsonl", "train");
  ASSERT_EQ(log.size(), static_cast<size_t>(kSteps));
  for (size_t i = 0; i < log.size(); ++i) EXPECT_EQ(log[i]["step"], static_cast<int64_t>(i + 1));
  // The loss falls: the last 10 steps' mean against the first 10's. L_cls
  // is not asked to: over a short run it rises while DINO's centre builds up
  // and the teacher's entropy grows from its sharp start (docs/mase-training.md).
  for (const char* k : {"total", "reg"})
    EXPECT_LT(MeanOf(log, kSteps - 10, kSteps, "loss", k), 0.9 * MeanOf(log, 0, 10, "loss", k))
        << k;
  // No collapse: DINO's two failure modes are one prototype taking every
  // sample (entropy -> 0, one prototype in use) and the uniform output
  // (entropy -> ln K). docs/mase-training.md states the floor.
  const double ln_k = std::log(64.0);  // configs/mase_tiny.json: head.out_dim 64
  for (size_t i = kSteps - 10; i < static_cast<size_t>(kSteps); ++i) {
    EXPECT_GT(log[i]["prototypes_used"].get<double>(), 1.0) << log[i].dump();
    EXPECT_GT(log[i]["teacher_entropy"].get<double>(), 0.1) << log[i].dump();
    EXPECT_LT(log[i]["teacher_entropy"].get<double>(), ln_k - 0.05) << log[i].dump();
    EXPECT_GT(log[i]["clips_per_s"].get<double>(), 0.0);
  }

  // 2. The same run killed with -9 after a checkpoint, then resumed.
  ASSERT_TRUE(KillWhen(
      PretrainArgs(root, "b", false),
      [&] {
        const auto list = io::ListCheckpoints(root / "b");
        return !list.empty() && list.back().first >= 20;
      },
      120));
  ASSERT_TRUE(Succeeded(RunCommand(JoinArgs(PretrainArgs(root, "b", true)))));
  const std::string final_name = "checkpoints/" + io::CheckpointDirName(kSteps);
  for (const char* f : {"model.safetensors", "optimizer.safetensors", "state.json"})
    EXPECT_EQ(io::ReadFile(root / ("a/" + final_name + "/" + f)),
              io::ReadFile(root / ("b/" + final_name + "/" + f)))
        << f << " differs after kill -9 and --resume";
  const std::vector<Json> resumed = LogRecords(root / "b/log.jsonl", "train");
  ASSERT_EQ(resumed.size(), log.size());
  for (size_t i = 0; i < log.size(); ++i)
    EXPECT_EQ(resumed[i]["loss"], log[i]["loss"]) << "step " << i + 1;

  // 3. The transferable module: the export holds exactly the checkpoint's
  // teacher.audio.* / teacher.fusion.* tensors under their names without
  // "teacher.", and they are not the student's.
  ASSERT_TRUE(Succeeded(RunCommand(kCli + " export-encoder --quiet --run " + (root / "a") +
                                   " --output " + (root / "enc"))));
  const io::TensorMap ck = io::LoadSafeTensors(root / ("a/" + final_name + "/model.safetensors"));
  const io::TensorMap enc = io::LoadSafeTensors(root / "enc/model.safetensors");
  ASSERT_FALSE(enc.empty());
  int64_t differs_from_student = 0;
  for (const auto& [name, t] : enc) {
    ASSERT_TRUE(name.rfind("audio.", 0) == 0 || name.rfind("fusion.", 0) == 0) << name;
    ASSERT_TRUE(ck.count("teacher." + name)) << name;
    EXPECT_TRUE(at::equal(t, ck.at("teacher." + name))) << name;
    if (ck.count("student." + name) && !at::equal(t, ck.at("student." + name)))
      ++differs_from_student;
  }
  for (const auto& [name, t] : ck)
    if (name.rfind("teacher.audio.", 0) == 0 || name.rfind("teacher.fusion.", 0) == 0)
      EXPECT_TRUE(enc.count(name.substr(8))) << name << " missing from the export";
  EXPECT_GT(differs_from_student, 0) << "the export equals the student";
  // A folder holding someone else's file is refused and left as it was.
  io::MakeDirs(root / "mine");
  io::WriteFileAtomic(root / "mine/notes.txt", "keep\n");
  EXPECT_FALSE(Succeeded(RunCommand(kCli + " export-encoder --quiet --run " + (root / "a") +
                                    " --output " + (root / "mine"))));
  EXPECT_EQ(io::ReadFile(root / "mine/notes.txt"), "keep\n");

  // 4. embed --model mase against the library on the same audio.
  std::string wav;
  for (const auto& e : std::filesystem::directory_iterator(root / "videos"))
    if (e.path().extension() == ".wav") wav = e.path().string();
  ASSERT_FALSE(wav.empty());
  ASSERT_TRUE(Succeeded(RunCommand(kCli + " embed --quiet --model mase --weights " +
                                   (root / "enc/model.safetensors") + " --input " + wav +
                                   " --output " + (root / "e.npz"))));
  const io::TensorMap got = io::ReadNpz(root / "e.npz");
  const mase::SpeechEncoder encoder = mase::SpeechEncoder::Load(root / "enc");
  const std::vector<float> signal = model::LoadUtterance(wav);
  c10::InferenceMode guard;
  const at::Tensor frames = encoder.Encode(signal);
  ASSERT_TRUE(got.count("features") && got.count("utterance"));
  EXPECT_EQ(got.at("features").size(0), std::llround(static_cast<double>(signal.size()) / 640.0));
  EXPECT_TRUE(at::allclose(got.at("features"), frames, 1e-5, 1e-6));
  EXPECT_TRUE(at::allclose(got.at("utterance"), frames.mean(0), 1e-5, 1e-6));

  // 5. Data parallel: 2 and 3 Gloo processes with their rows of a global
  // batch of 6 compute what one process computes with the whole batch
  // (masks and modality dropout drawn for the whole batch, DINO's centre over
  // it), and a distributed run resumes bit for bit.
  io::MakeDirs(root / "dp");
  testing::CheckDataParallel(root / "dp", [&](const std::string& run, bool resume,
                                              bool distributed) {
    std::vector<std::string> a = {kCli,           "pretrain", "--data",
                                  root / "cache", "--output", run,
                                  "--quiet",      "--config", SourcePath("configs/mase_tiny.json")};
    for (const char* s : {"train.device=cpu", "train.batch=6", "train.steps=6", "train.log_every=1",
                          "train.checkpoint_every=3"})
      a.insert(a.end(), {"--set", s});
    if (resume) a.push_back("--resume");
    if (distributed) a.push_back("--distributed");
    return a;
  });
}

}  // namespace
}  // namespace ethead::train
