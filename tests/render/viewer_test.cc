// The `ethead view` page in a real browser (docs/viewer.md): headless
// Chromium (Debian's package, software GL through SwiftShader) opens the page
// at frame k, the canvas is read back as PNG, and it must match the OpenGL
// preview (`ethead render --still`) of the same frame: foreground IoU and SSIM
// above the documented thresholds, and clearly below them against the
// preview of a frame 20 later (so the comparison can fail).
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "common/test_util.h"
#include "ethead/flame/sequence.h"
#include "ethead/flame/synthetic.h"
#include "ethead/io/file_util.h"

namespace ethead::render {
namespace {

using ethead::testing::CommandResult;
using ethead::testing::HaveProgram;
using ethead::testing::LastJsonLine;
using ethead::testing::RunCommand;
using ethead::testing::RunPython;
using ethead::testing::Succeeded;
using ethead::testing::TempDir;

const std::string kCli = ETHEAD_CLI;
// Thresholds of docs/viewer.md.
constexpr double kMinIou = 0.97, kMinSsim = 0.97, kMaxMad = 4.0;

std::string Quote(const std::string& s) { return "'" + s + "'"; }

// 16-bit mono PCM WAV of a 220 Hz tone, `seconds` long.
std::string Wav(double seconds) {
  const uint32_t rate = 16000, n = static_cast<uint32_t>(seconds * rate);
  std::string w;
  auto u32 = [&](uint32_t v) { w.append(reinterpret_cast<const char*>(&v), 4); };
  auto u16 = [&](uint16_t v) { w.append(reinterpret_cast<const char*>(&v), 2); };
  w += "RIFF";
  u32(36 + 2 * n);
  w += "WAVEfmt ";
  u32(16);
  u16(1);
  u16(1);
  u32(rate);
  u32(2 * rate);
  u16(2);
  u16(16);
  w += "data";
  u32(2 * n);
  for (uint32_t i = 0; i < n; ++i)
    u16(static_cast<uint16_t>(static_cast<int16_t>(8000 * std::sin(2 * M_PI * 220 * i / rate))));
  return w;
}

TEST(Viewer, BrowserFrameMatchesOpenGlPreview) {
  if (!HaveProgram("chromium"))
    GTEST_SKIP() << "chromium missing (Debian package chromium; scripts/setup.sh installs it)";
  TempDir tmp;
  flame::WriteSyntheticFlame(tmp.path(), 1);
  const std::string model = tmp / "model.npz", seq = tmp / "seq.npz", page = tmp / "view.html";
  // 40 frames: the jaw opens wide, the head turns by up to 0.5 rad.
  const int64_t T = 40;
  flame::FlameSequence s;
  const at::Tensor t = at::arange(T, at::kFloat);
  at::manual_seed(2);
  s.exp = at::randn({T, 50}) * 0.3;
  s.jaw = at::zeros({T, 3});
  s.jaw.select(1, 0).copy_(0.14 * (1 - at::cos(t * 0.16)));
  s.neck = at::stack({0.15 * at::sin(t * 0.12), 0.5 * at::sin(t * 0.08), at::zeros({T})}, 1);
  s.shape = at::randn({100});
  flame::WriteFlameSequence(seq, s);
  io::WriteFileAtomic(tmp / "clip.wav", Wav(T / 25.0));

  ASSERT_TRUE(
      Succeeded(RunCommand(kCli + " view " + Quote(seq) + " --flame " + Quote(model) + " --audio " +
                           Quote(tmp / "clip.wav") + " --output " + Quote(page))));
  const int k = 12;
  for (int f : {k, k + 20}) {
    ASSERT_TRUE(
        Succeeded(RunCommand(kCli + " render --flame " + Quote(model) + " --input " + Quote(seq) +
                             " --output " + Quote(tmp / "preview.mp4") + " --size 256 --still " +
                             Quote(tmp / ("preview_" + std::to_string(f) + ".png")) +
                             " --still-frame " + std::to_string(f))));
  }
  // The page at frame k, camera fitted to that frame as `render --still` does.
  const std::string dom = tmp / "dom.txt";
  const CommandResult browser = RunCommand(
      "chromium --headless=new --no-sandbox --use-gl=angle --use-angle=swiftshader "
      "--enable-unsafe-swiftshader --hide-scrollbars --window-size=256,256 "
      "--virtual-time-budget=30000 --dump-dom " +
      Quote("file://" + page + "?frame=" + std::to_string(k) + "&camera=frame&size=256") + " > " +
      Quote(dom) + " 2>/dev/null");
  ASSERT_TRUE(Succeeded(browser));
  const std::string text = io::ReadFile(dom);
  const size_t error = text.find("<pre id=\"ethead-error\">");
  ASSERT_EQ(error, std::string::npos) << text.substr(error, 2000);
  ASSERT_NE(text.find("id=\"ethead-frame\">data:image/png;base64,"), std::string::npos)
      << "the page did not render frame " << k << " within the time budget";

  const CommandResult same =
      RunPython("render/compare_images.py", Quote(dom) + " " + Quote(tmp / "preview_12.png"));
  ASSERT_TRUE(Succeeded(same));
  const CommandResult other =
      RunPython("render/compare_images.py", Quote(dom) + " " + Quote(tmp / "preview_32.png"));
  ASSERT_TRUE(Succeeded(other));
  const nlohmann::json a = LastJsonLine(same.output), b = LastJsonLine(other.output);
  std::printf("frame %d vs preview %d: %s\nframe %d vs preview %d: %s\n", k, k, a.dump().c_str(), k,
              k + 20, b.dump().c_str());
  EXPECT_EQ(a["size"], nlohmann::json({256, 256}));
  EXPECT_GT(a["iou"].get<double>(), kMinIou);
  EXPECT_GT(a["ssim"].get<double>(), kMinSsim);
  EXPECT_LT(a["mad"].get<double>(), kMaxMad);
  // The comparison tells frames apart.
  EXPECT_LT(b["iou"].get<double>(), kMinIou);
  EXPECT_LT(b["ssim"].get<double>(), kMinSsim);
  EXPECT_GT(b["mad"].get<double>(), kMaxMad);
  EXPECT_LT(b["ssim"].get<double>(), a["ssim"].get<double>());
}

}  // namespace
}  // namespace ethead::render
