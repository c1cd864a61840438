// Offscreen rendering of the synthetic FLAME head opening and closing its
// jaw, checked by pixel statistics: the mouth region changes, the background
// and the forehead do not, and closing again gives back the first image.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "common/test_util.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/regions.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/render/mesh_renderer.h"
#include "ethead/render/preview.h"

namespace ethead::render {
namespace {

using ethead::testing::CommandResult;
using ethead::testing::RunCommand;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

struct Scene {
  flame::FlameModel model;
  flame::FlameRegions regions;
  flame::FlameSequence seq;
  at::Tensor verts;  // (T, V, 3)
};

// Jaw 0 -> 0.35 rad -> 0 over 9 frames, nothing else moving.
const Scene& GetScene() {
  static const Scene scene = [] {
    Scene s;
    const flame::SyntheticFlame synth = flame::MakeSyntheticFlame(0);
    s.model = flame::FlameModel::FromArrays(synth.model, "synthetic");
    s.regions = flame::FlameRegions(synth.regions, "synthetic");
    const int64_t T = 9;
    s.seq.exp = at::zeros({T, 50});
    s.seq.neck = at::zeros({T, 3});
    s.seq.jaw = at::zeros({T, 3});
    s.seq.jaw.select(1, 0).copy_(0.35 * at::sin(at::arange(T, at::kFloat) * (3.14159265 / 8)));
    s.seq.jaw[T - 1][0] = 0.0;
    s.seq.shape = at::zeros({100});
    s.verts = flame::SequenceVertices(s.model, s.seq, false);
    return s;
  }();
  return scene;
}

// Mean absolute difference of two images inside [r0, r1) x [c0, c1).
double MeanDiff(const at::Tensor& a, const at::Tensor& b, int64_t r0, int64_t r1, int64_t c0,
                int64_t c1) {
  return (a.slice(0, r0, r1).slice(1, c0, c1).to(at::kFloat) -
          b.slice(0, r0, r1).slice(1, c0, c1).to(at::kFloat))
      .abs()
      .mean()
      .item<double>();
}

TEST(MeshRenderer, JawOpeningChangesTheMouthOnly) {
  const Scene& s = GetScene();
  const int size = 192;
  MeshRenderer renderer(size, size);
  EXPECT_FALSE(renderer.Description().empty());
  const Camera cam = FitCamera(s.verts, View::kFront);
  // Occlusion of the closed mouth: the pocket behind the lips is hidden.
  const at::Tensor ambient = renderer.AmbientOcclusion(s.verts[0], s.model.faces());
  at::Tensor pocket = at::arange(3730, 3931);  // the synthetic mouth pocket
  EXPECT_LT(ambient.index_select(0, pocket).mean().item<float>(), 0.1);
  EXPECT_GT(ambient.index_select(0, s.regions.Get("forehead")).mean().item<float>(), 0.8);
  std::vector<at::Tensor> frames;
  for (int64_t t = 0; t < s.verts.size(0); ++t)
    frames.push_back(renderer.Render(s.verts[t], s.model.faces(), cam, ambient));
  ASSERT_EQ(frames[0].sizes(), (at::IntArrayRef{size, size, 3}));
  ASSERT_EQ(frames[0].scalar_type(), at::kByte);

  // The head covers a good part of the picture and is shaded, not flat.
  const at::Tensor bg = frames[0][0][0].to(at::kInt);
  const at::Tensor is_head = (frames[0].to(at::kInt) - bg).abs().sum(2) > 12;
  const double coverage = is_head.to(at::kFloat).mean().item<double>();
  EXPECT_GT(coverage, 0.12);
  EXPECT_LT(coverage, 0.9);
  EXPECT_GT(at::masked_select(frames[0].select(2, 0), is_head).to(at::kFloat).std().item<double>(),
            10.0);

  // Mouth box: the projected lips of the closed and the open frame.
  at::Tensor lips = s.regions.Get("lips");
  at::Tensor px = at::cat({ProjectToPixels(s.verts[0].index_select(0, lips), cam, size, size),
                           ProjectToPixels(s.verts[4].index_select(0, lips), cam, size, size)});
  const int64_t c0 = std::max<int64_t>(0, px.select(1, 0).min().item<float>());
  const int64_t c1 = std::min<int64_t>(size, px.select(1, 0).max().item<float>() + 1);
  const int64_t r0 = std::max<int64_t>(0, px.select(1, 1).min().item<float>());
  const int64_t r1 = std::min<int64_t>(size, px.select(1, 1).max().item<float>() + 1);
  ASSERT_GT(c1 - c0, 10);
  ASSERT_GT(r1 - r0, 5);
  at::Tensor forehead = s.regions.Get("forehead");
  at::Tensor fpx = ProjectToPixels(s.verts[0].index_select(0, forehead), cam, size, size);
  const int64_t fr0 = fpx.select(1, 1).min().item<float>(),
                fr1 = fpx.select(1, 1).max().item<float>();
  const int64_t fc0 = fpx.select(1, 0).min().item<float>(),
                fc1 = fpx.select(1, 0).max().item<float>();

  const double mouth_open = MeanDiff(frames[0], frames[4], r0, r1, c0, c1);
  EXPECT_GT(mouth_open, 10.0) << "mouth box rows " << r0 << ".." << r1 << " cols " << c0 << ".."
                              << c1;
  EXPECT_GT(MeanDiff(frames[0], frames[2], r0, r1, c0, c1), 5.0);              // half open
  EXPECT_LT(MeanDiff(frames[0], frames[4], fr0, fr1 + 1, fc0, fc1 + 1), 0.5);  // forehead still
  // Background corners never change and hold the clear colour.
  for (const auto& f : frames)
    for (int64_t r : {0, size - 12})
      for (int64_t c : {0, size - 12}) {
        EXPECT_EQ(MeanDiff(f, frames[0], r, r + 12, c, c + 12), 0.0);
        EXPECT_TRUE(at::equal(f[r][c], frames[0][0][0]));
      }
  // Closed again: the same picture as the first frame.
  EXPECT_LE((frames.back().to(at::kInt) - frames[0].to(at::kInt)).abs().max().item<int>(), 1);
  std::printf("mouth box mean |diff| closed vs open: %.1f (of 255), head coverage %.2f, %s\n",
              mouth_open, coverage, renderer.Description().c_str());
}

TEST(MeshRenderer, ProjectionMatchesTheRenderedSilhouette) {
  const Scene& s = GetScene();
  const int size = 128;
  MeshRenderer renderer(size, size);
  const Camera cam = FitCamera(s.verts[0], View::kSide);
  const at::Tensor img = renderer.Render(s.verts[0], s.model.faces(), cam);
  // The nose tip (the most forward vertex) projects onto head pixels, in the
  // right half of a side view (the face looks to the right).
  const int64_t tip = s.verts[0].select(1, 2).argmax().item<int64_t>();
  at::Tensor px = ProjectToPixels(s.verts[0].slice(0, tip, tip + 1), cam, size, size)[0];
  const int64_t col = px[0].item<float>() - 1, row = px[1].item<float>();
  EXPECT_GT(col, size / 2);
  EXPECT_GT((img[row][col].to(at::kInt) - img[0][0].to(at::kInt)).abs().sum().item<int>(), 12);
  EXPECT_THROW(ParseView("top"), Error);
}

TEST(Preview, VideoWithAudioAndStill) {
  const Scene& s = GetScene();
  TempDir tmp;
  // One second of a 440 Hz tone, written by Python's wave module.
  const std::string wav = tmp.Path("tone.wav");
  CommandResult r = RunCommand(
      std::string(ETHEAD_PYTHON) +
      " -c \"import wave,numpy as np; x=(0.3*np.sin(2*np.pi*440*np.arange(16000)/16000)*32767)"
      ".astype('<i2'); w=wave.open('" +
      wav +
      "','wb'); w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000); "
      "w.writeframes(x.tobytes()); w.close()\"");
  ASSERT_TRUE(Succeeded(r));
  PreviewOptions opts;
  opts.size = 96;
  opts.view = View::kBoth;
  opts.fps = 25;
  opts.audio = wav;
  const std::string out = tmp.Path("preview.mp4");
  const bool muxed = WritePreviewVideo(out, s.verts, s.model.faces(), opts);
  EXPECT_EQ(muxed, FfmpegAvailable());
  cv::VideoCapture cap(out);
  ASSERT_TRUE(cap.isOpened());
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_WIDTH)), 192);
  EXPECT_EQ(static_cast<int>(cap.get(cv::CAP_PROP_FRAME_HEIGHT)), 96);
  int frames = 0;
  cv::Mat m;
  while (cap.read(m)) ++frames;
  EXPECT_EQ(frames, s.verts.size(0));
  if (FfmpegAvailable()) {
    r = RunCommand("ffprobe -v error -show_entries stream=codec_type -of csv=p=0 " + out);
    EXPECT_NE(r.output.find("audio"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("video"), std::string::npos) << r.output;
  }
  // No temporary files are left beside the output.
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(tmp.path()))
    entries += e.is_regular_file();
  EXPECT_EQ(entries, 2);  // tone.wav, preview.mp4

  // The CLI end to end: model and sequence files in, video and PNG out.
  flame::WriteSyntheticFlame(tmp.Path("synth"), 0);
  flame::WriteFlameSequence(tmp.Path("seq.npz"), s.seq);
  r = RunCommand(std::string(ETHEAD_CLI) + " render --quiet --flame " +
                 tmp.Path("synth/model.npz") + " --input " + tmp.Path("seq.npz") + " --output " +
                 tmp.Path("cli.mp4") + " --size 64 --view side" + " --still " +
                 tmp.Path("still.png") + " --still-frame 4");
  ASSERT_TRUE(Succeeded(r));
  cv::Mat still = cv::imread(tmp.Path("still.png"));
  EXPECT_EQ(still.cols, 64);
  EXPECT_EQ(still.rows, 64);
  EXPECT_TRUE(std::filesystem::file_size(tmp.Path("cli.mp4")) > 1000);
  // Without ffmpeg on the PATH: a silent video and a warning that says so.
  r = RunCommand("env PATH=/nonexistent " + std::string(ETHEAD_CLI) + " render --flame " +
                 tmp.Path("synth/model.npz") + " --input " + tmp.Path("seq.npz") + " --output " +
                 tmp.Path("silent.mp4") + " --size 32 --audio " + wav);
  ASSERT_TRUE(Succeeded(r));
  EXPECT_NE(r.output.find("ffmpeg is not installed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("WITHOUT audio"), std::string::npos) << r.output;
  EXPECT_TRUE(std::filesystem::exists(tmp.Path("silent.mp4")));
  r = RunCommand(std::string(ETHEAD_CLI) + " render --flame " + tmp.Path("synth/model.npz") +
                 " --input " + tmp.Path("seq.npz") + " --output " + tmp.Path("x.mp4") +
                 " --audio " + tmp.Path("none.wav"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("none.wav"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace ethead::render
