// ethead render: FLAME sequence -> shaded preview video with the clip's audio.
#include <cstdio>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/output_policy.h"
#include "ethead/render/preview.h"

namespace ethead::tools {

int RenderMain(int argc, char** argv) {
  std::string flame_path, input, audio, output, view = "front", still, device = "cpu";
  bool zero_pose = false;
  int64_t size = 512, still_frame = -1;
  ArgParser args("ethead render",
                 "ethead render --flame model.npz --input seq.npz [--audio clip.wav] "
                 "--output preview.mp4 [--view front|side|both] [--zero-pose]",
                 "Renders every frame of a FLAME sequence offscreen with OpenGL (EGL, "
                 "headless) as a shaded mesh and encodes an MPEG-4 video at the sequence's "
                 "frame rate; with --audio the sound is muxed in by the ffmpeg tool.");
  args.AddString("flame", &flame_path, "FLAME model .npz (scripts/convert_flame.py)", true);
  args.AddString("input", &input, "sequence .npz (exp, jaw, neck, shape, fps)", true);
  args.AddString("audio", &audio, "WAV/FLAC to mux into the video (needs ffmpeg)");
  args.AddString("output", &output, "video file (.mp4)", true);
  args.AddString("view", &view, "front, side or both (side by side); default front");
  args.AddFlag("zero-pose", &zero_pose, "zero the head rotation (neck), keep the jaw");
  args.AddInt("size", &size, "pixels per view (square), default 512");
  args.AddString("still", &still, "also write one frame as a PNG here");
  args.AddInt("still-frame", &still_frame, "frame for --still (default: the middle one)");
  args.AddString("device", &device, "device for skinning: auto, cpu or cuda[:N] (default cpu)");
  args.SetEpilog(
      "examples:\n"
      "  ethead render --flame model.npz --input clip.npz --audio clip.wav --output clip.mp4\n"
      "  ethead render --flame model.npz --input clip.npz --output clip.mp4 --view both "
      "--zero-pose\n");
  if (!args.Parse(argc, argv)) return 0;
  render::PreviewOptions opts;
  opts.view = render::ParseView(view);
  ETHEAD_CHECK(size >= 16 && size <= 4096, "--size ", size, " pixels is outside [16, 4096]");
  opts.size = static_cast<int>(size);
  opts.audio = audio;
  // Every argument and output checked before the rendering starts.
  io::CheckOutputFile(output);
  io::CheckNoAlias(output, {flame_path, input, audio});
  if (!still.empty()) {
    io::CheckOutputFile(still);
    io::CheckNoAlias(still, {flame_path, input, audio, output});
  }
  const flame::FlameSequence seq = flame::ReadFlameSequence(input);
  opts.fps = seq.fps;
  render::ValidatePreviewOptions(opts);
  ETHEAD_CHECK(still_frame >= -1, "--still-frame ", still_frame, " is negative");
  ETHEAD_CHECK(still_frame < seq.frames(), "--still-frame ", still_frame,
               " is beyond the last frame ", seq.frames() - 1, " of '", input, "'");
  const flame::FlameModel model = flame::FlameModel::Load(flame_path).To(ParseDevice(device));
  opts.occlusion_reference = model.v_template();
  const at::Tensor verts = flame::SequenceVertices(model, seq, zero_pose);
  const bool sound = render::WritePreviewVideo(output, verts, model.faces(), opts);
  std::printf("wrote %s: %lld frames at %g fps, %s\n", output.c_str(),
              static_cast<long long>(verts.size(0)), seq.fps,
              audio.empty() ? "no audio requested" : (sound ? "with audio" : "WITHOUT audio"));
  if (!still.empty()) {
    const int64_t t = still_frame >= 0 ? still_frame : verts.size(0) / 2;
    render::RenderSequence(verts.slice(0, t, t + 1), model.faces(), opts,
                           [&](int64_t, const at::Tensor& rgb) { render::WritePng(still, rgb); });
    std::printf("wrote %s (frame %lld)\n", still.c_str(), static_cast<long long>(t));
  }
  return 0;
}

}  // namespace ethead::tools
