#include "ethead/tracking/tracker_import.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "ethead/backbones/align.h"
#include "ethead/core/error.h"
#include "ethead/core/rates.h"
#include "ethead/flame/motion_filters.h"
#include "ethead/io/npy.h"

namespace ethead::tracking {

TrackerFormat ParseTrackerFormat(const std::string& name) {
  if (name == "smirk") return TrackerFormat::kSmirk;
  if (name == "emoca") return TrackerFormat::kEmoca;
  if (name == "flame") return TrackerFormat::kFlame;
  ETHEAD_FAIL("unknown tracker format '", name, "' (expected smirk, emoca or flame)");
}

const char* TrackerFormatName(TrackerFormat format) {
  switch (format) {
    case TrackerFormat::kSmirk:
      return "smirk";
    case TrackerFormat::kEmoca:
      return "emoca";
    case TrackerFormat::kFlame:
      return "flame";
  }
  return "?";
}

namespace {

struct Member {
  const char* name;
  int64_t columns;  // -1: a scalar (fps); 0: (N,) (valid)
  bool required;
};

std::string Names(const std::vector<Member>& spec) {
  std::string s;
  for (const auto& m : spec) {
    if (!s.empty()) s += ", ";
    s += m.name;
    if (m.columns > 0) s += StrCat(" (N, ", m.columns, ")");
    if (m.columns == 0) s += " (N,)";
    if (!m.required) s += " [optional]";
  }
  return s;
}

// The member as float64 (N, columns), checked.
at::Tensor Rows(const io::TensorMap& m, const char* name, int64_t columns, const std::string& path,
                const std::string& format) {
  const at::Tensor& t = m.at(name);
  ETHEAD_CHECK(at::isFloatingType(t.scalar_type()), "'", path, "': array '", name, "' of the ",
               format, " format must be floating point, got ", t.scalar_type());
  ETHEAD_CHECK(t.dim() == 2 && t.size(1) == columns && t.size(0) > 0, "'", path, "': array '", name,
               "' of the ", format, " format must have shape (N, ", columns, "), got ", t.sizes());
  return t.to(at::kDouble).contiguous();
}

double ScalarFps(const io::TensorMap& m, const std::string& path) {
  const at::Tensor& t = m.at("fps");
  ETHEAD_CHECK(t.numel() == 1 && (at::isFloatingType(t.scalar_type()) ||
                                  at::isIntegralType(t.scalar_type(), false)),
               "'", path, "': array 'fps' must be one number, got shape ", t.sizes(), " of ",
               t.scalar_type());
  const double fps = t.to(at::kDouble).reshape({}).item<double>();
  ETHEAD_CHECK(std::isfinite(fps) && fps > 0, "'", path, "': fps must be > 0, got ", fps);
  return fps;
}

}  // namespace

TrackedFrames ReadTrackerFile(const std::string& path, TrackerFormat format, double video_fps) {
  const std::string fmt = TrackerFormatName(format);
  TrackedFrames f;
  if (format == TrackerFormat::kFlame) {
    const flame::FlameSequence seq = flame::ReadFlameSequence(path);
    f.rotation = seq.neck.to(at::kDouble).contiguous();
    f.jaw = seq.jaw.to(at::kDouble).contiguous();
    f.exp = seq.exp.to(at::kDouble).contiguous();
    const at::Tensor shape = seq.shape.to(at::kDouble).reshape({1, -1});
    ETHEAD_CHECK(shape.size(1) >= 100, "'", path, "': array 'shape' has ", shape.size(1),
                 " coefficients, expected at least 100");
    f.shape = shape.expand({seq.frames(), shape.size(1)}).contiguous();
    f.valid = at::ones({seq.frames()}, at::kBool);
    f.fps = video_fps > 0 ? video_fps : seq.fps;
    f.rotation_is_neck = true;
    return f;
  }
  const io::TensorMap m = io::ReadNpz(path);
  static const Member kSmirk[] = {{"pose_params", 3, true},    {"cam", 3, true},
                                  {"shape_params", 300, true}, {"expression_params", 50, true},
                                  {"jaw_params", 3, true},     {"eyelid_params", 2, true}};
  static const Member kEmoca[] = {
      {"pose", 6, true}, {"exp", 50, true}, {"shape", 100, true}, {"cam", 3, true}};
  std::vector<Member> spec;
  if (format == TrackerFormat::kSmirk) {
    for (const Member& m : kSmirk) spec.push_back(m);
  } else {
    for (const Member& m : kEmoca) spec.push_back(m);
  }
  spec.push_back({"fps", -1, video_fps <= 0});
  spec.push_back({"valid", 0, false});
  std::set<std::string> known;
  for (const auto& s : spec) {
    known.insert(s.name);
    if (!s.required || m.count(s.name)) continue;
    if (std::string(s.name) == "fps") {
      ETHEAD_FAIL("'", path, "': no array 'fps' and no --video-fps: the frame rate is unknown");
    }
    ETHEAD_FAIL("'", path, "': no array '", s.name, "' (the ", fmt, " format has ", Names(spec),
                ")");
  }
  for (const auto& [name, t] : m) {
    ETHEAD_CHECK(known.count(name), "'", path, "': unexpected array '", name, "' (the ", fmt,
                 " format has ", Names(spec), ")");
  }
  f.fps = video_fps > 0 ? video_fps : ScalarFps(m, path);
  if (format == TrackerFormat::kSmirk) {
    f.rotation = Rows(m, "pose_params", 3, path, fmt);
    f.jaw = Rows(m, "jaw_params", 3, path, fmt);
    f.exp = Rows(m, "expression_params", 50, path, fmt);
    f.shape = Rows(m, "shape_params", 300, path, fmt);
    Rows(m, "cam", 3, path, fmt);
    Rows(m, "eyelid_params", 2, path, fmt);  // checked, then dropped: FLAME 2020 has no eyelids
  } else {
    const at::Tensor pose = Rows(m, "pose", 6, path, fmt);
    f.rotation = pose.narrow(1, 0, 3).contiguous();
    f.jaw = pose.narrow(1, 3, 3).contiguous();
    f.exp = Rows(m, "exp", 50, path, fmt);
    f.shape = Rows(m, "shape", 100, path, fmt);
    Rows(m, "cam", 3, path, fmt);
  }
  const int64_t n = f.exp.size(0);
  for (const auto& s : spec) {
    if (s.columns <= 0 || !m.count(s.name)) continue;
    ETHEAD_CHECK(m.at(s.name).size(0) == n, "'", path, "': array '", s.name, "' has ",
                 m.at(s.name).size(0), " rows, the other arrays ", n);
  }
  if (m.count("valid")) {
    const at::Tensor& v = m.at("valid");
    ETHEAD_CHECK(v.dim() == 1 && v.size(0) == n, "'", path, "': array 'valid' must have shape (", n,
                 ",), got ", v.sizes());
    const bool integral =
        v.scalar_type() == at::kBool || at::isIntegralType(v.scalar_type(), /*includeBool=*/false);
    ETHEAD_CHECK(integral, "'", path, "': array 'valid' must be bool (or 0/1 integers), got ",
                 v.scalar_type());
    const at::Tensor as_long = v.to(at::kLong);
    ETHEAD_CHECK(((as_long == 0) | (as_long == 1)).all().item<bool>(), "'", path,
                 "': array 'valid' holds values other than 0 and 1");
    f.valid = as_long.to(at::kBool).contiguous();
  } else {
    f.valid = at::ones({n}, at::kBool);
  }
  return f;
}

void ImportConfig::Validate() const {
  ETHEAD_CHECK(max_rotation_speed_deg > 0, "max_rotation_speed_deg: expected > 0, got ",
               max_rotation_speed_deg);
  ETHEAD_CHECK(max_gap_seconds >= 0, "max_gap_seconds: expected >= 0, got ", max_gap_seconds);
  ETHEAD_CHECK(long_gap == "split" || long_gap == "drop",
               "long_gap: expected \"split\" or \"drop\", got \"", long_gap, "\"");
  ETHEAD_CHECK(min_segment_seconds > 0, "min_segment_seconds: expected > 0, got ",
               min_segment_seconds);
  ETHEAD_CHECK(max_av_mismatch_seconds >= 0, "max_av_mismatch_seconds: expected >= 0, got ",
               max_av_mismatch_seconds);
  for (auto [key, w] :
       {std::pair<const char*, int64_t>{"smooth_coefficients_window", smooth_coefficients_window},
        {"smooth_rotations_window", smooth_rotations_window}}) {
    ETHEAD_CHECK(w >= 1 && w % 2 == 1, key, ": expected an odd number >= 1 (1 = off), got ", w);
    ETHEAD_CHECK(w == 1 || smooth_order < w, key, " (", w, ") must exceed smooth_order (",
                 smooth_order, ")");
  }
  ETHEAD_CHECK(smooth_order >= 0, "smooth_order: expected >= 0, got ", smooth_order);
  ETHEAD_CHECK(!mead_view.empty(), "mead_view: expected a MEAD camera view (e.g. front)");
}

namespace {

// Per-column median of the rows where `keep` is true. x (N, C) -> (C,).
at::Tensor MedianRows(const at::Tensor& x, const std::vector<int64_t>& keep) {
  const at::Tensor rows = x.index_select(0, at::tensor(keep, at::TensorOptions().dtype(at::kLong)));
  // The lower median for an even count, as torch.median does.
  return std::get<0>(rows.median(0));
}

}  // namespace

std::vector<ConvertedClip> ConvertTracking(const TrackedFrames& frames,
                                           const std::vector<float>& audio,
                                           const ImportConfig& config, ConversionReport* report) {
  config.Validate();
  ConversionReport local;
  ConversionReport& r = report ? *report : local;
  r = ConversionReport{};
  const int64_t n = frames.frames();
  const double fps = frames.fps;
  r.frames = n;
  ETHEAD_CHECK(n > 0, "the tracker file has no frames");
  ETHEAD_CHECK(!audio.empty(), "the audio is empty");

  const double video_s = static_cast<double>(n) / fps;
  const double audio_s = static_cast<double>(audio.size()) / kSpeechRate;
  ETHEAD_CHECK(std::abs(video_s - audio_s) <= config.max_av_mismatch_seconds + 1e-9,
               "the audio lasts ", audio_s, " s but the video ", video_s, " s (", n, " frames at ",
               fps, " fps): more than max_av_mismatch_seconds = ", config.max_av_mismatch_seconds,
               " apart");

  // Lost frames: the tracker's flag and non-finite values.
  const at::Tensor all = at::cat({frames.rotation, frames.jaw, frames.exp, frames.shape}, 1);
  const at::Tensor finite = at::isfinite(all).all(1);
  const at::Tensor ok_t = (frames.valid.to(at::kBool) & finite).contiguous();
  std::vector<char> ok(n);
  for (int64_t i = 0; i < n; ++i) ok[i] = ok_t.data_ptr<bool>()[i];
  for (int64_t i = 0; i < n; ++i) r.lost += !ok[i];
  ETHEAD_CHECK(r.lost < n, "all ", n, " frames are lost (the tracker's valid flag or NaN/Inf)");

  const int64_t max_gap = static_cast<int64_t>(std::floor(config.max_gap_seconds * fps + 1e-9));
  // Implausible jumps: compared with the last accepted frame; after a run
  // longer than the short-gap limit the next frame is accepted as a new start.
  {
    const at::Tensor rot =
        at::where(finite.unsqueeze(1), frames.rotation, at::zeros_like(frames.rotation))
            .contiguous();
    const double max_speed = config.max_rotation_speed_deg * M_PI / 180.0;
    int64_t anchor = -1;
    for (int64_t i = 0; i < n; ++i) {
      if (!ok[i]) continue;
      if (anchor >= 0 && i - anchor - 1 <= max_gap) {
        const at::Tensor pair = at::stack({rot[anchor], rot[i]});
        const double angle = flame::StepAngles(pair)[1].item<double>();
        if (angle * fps / static_cast<double>(i - anchor) > max_speed) {
          ok[i] = 0;
          ++r.jumps;
          continue;
        }
      }
      anchor = i;
    }
  }

  // Runs of bad frames; long ones cut the clip into parts.
  std::vector<std::pair<int64_t, int64_t>> parts;  // [first, last] source frames, inclusive
  {
    int64_t i = 0, start = -1;
    while (i < n) {
      if (ok[i]) {
        if (start < 0) start = i;
        ++i;
        continue;
      }
      int64_t j = i;
      while (j < n && !ok[j]) ++j;
      if (j - i > max_gap) {
        ++r.long_gaps;
        if (start >= 0) parts.push_back({start, i - 1});
        start = -1;
      } else {
        // A short run: interpolated (at either end of the clip: the nearest
        // good frame held). Runs are maximal, so one never follows a long gap.
        r.filled += j - i;
        if (start < 0) start = i;
      }
      i = j;
    }
    if (start >= 0) parts.push_back({start, n - 1});
  }
  if (r.long_gaps > 0 && config.long_gap == "drop") {
    r.dropped = true;
    return {};
  }

  std::vector<int64_t> good;
  for (int64_t i = 0; i < n; ++i)
    if (ok[i]) good.push_back(i);
  at::Tensor rotation = frames.rotation;
  if (config.neck_relative_to_median && !frames.rotation_is_neck) {
    const at::Tensor median = MedianRows(frames.rotation, good);
    rotation = flame::RelativeRotation(median.unsqueeze(0), frames.rotation);
  }
  const at::Tensor shape = MedianRows(frames.shape.narrow(1, 0, 100), good).to(at::kFloat);

  // Fractional position of every source frame among the good frames: good
  // frames are integers, frames of a run between good ones are spaced evenly.
  std::vector<double> cpos(n);
  {
    size_t k = 0;
    for (int64_t i = 0; i < n; ++i) {
      while (k < good.size() && good[k] < i) ++k;
      if (k < good.size() && good[k] == i) {
        cpos[i] = static_cast<double>(k);
      } else if (k == 0) {
        cpos[i] = 0;
      } else if (k == good.size()) {
        cpos[i] = static_cast<double>(good.size() - 1);
      } else {
        const double a = static_cast<double>(good[k - 1]), b = static_cast<double>(good[k]);
        cpos[i] = static_cast<double>(k - 1) + (static_cast<double>(i) - a) / (b - a);
      }
    }
  }
  const at::Tensor gidx = at::tensor(good, at::TensorOptions().dtype(at::kLong));
  const at::Tensor g_rot = rotation.index_select(0, gidx);
  const at::Tensor g_jaw = frames.jaw.index_select(0, gidx);
  const at::Tensor g_exp = frames.exp.index_select(0, gidx);

  std::vector<ConvertedClip> out;
  for (const auto& [first, last] : parts) {
    const double t0 = static_cast<double>(first) / fps;
    const double t1 = static_cast<double>(last + 1) / fps;
    if (t1 - t0 < config.min_segment_seconds - 1e-9) {
      ++r.short_parts;
      continue;
    }
    ConvertedClip c;
    c.start_seconds = t0;
    const bool whole = parts.size() == 1 && first == 0 && last == n - 1;
    const int64_t s0 = whole ? 0 : std::llround(t0 * kSpeechRate);
    const int64_t s1 = whole ? static_cast<int64_t>(audio.size())
                             : std::min<int64_t>(std::llround(t1 * kSpeechRate),
                                                 static_cast<int64_t>(audio.size()));
    if (s1 - s0 < static_cast<int64_t>(config.min_segment_seconds * kSpeechRate)) {
      ++r.short_parts;
      continue;
    }
    c.audio.assign(audio.begin() + s0, audio.begin() + s1);
    const int64_t frames_out = backbones::MotionFrames(s1 - s0, kSpeechRate, kMotionFps);
    // Output frame j sits at t0 + j / 25 s: source frame p = that time x fps,
    // clamped to the part, mapped to a position among the good frames.
    std::vector<double> pos(frames_out);
    for (int64_t j = 0; j < frames_out; ++j) {
      double p = (t0 + static_cast<double>(j) / kMotionFps) * fps;
      p = std::min(std::max(p, static_cast<double>(first)), static_cast<double>(last));
      const int64_t a = static_cast<int64_t>(std::floor(p));
      const int64_t b = std::min(a + 1, last);
      const double u = p - static_cast<double>(a);
      pos[j] = (1 - u) * cpos[a] + u * cpos[b];
    }
    const at::Tensor p = at::tensor(pos, at::TensorOptions().dtype(at::kDouble));
    at::Tensor exp = flame::InterpolateRows(g_exp, p);
    at::Tensor jaw = flame::SlerpRows(g_jaw, p);
    at::Tensor neck = flame::SlerpRows(g_rot, p);
    if (config.smooth_coefficients_window > 1) {
      exp = flame::SavitzkyGolay(exp, config.smooth_coefficients_window, config.smooth_order);
      jaw = flame::SmoothRotations(jaw, config.smooth_coefficients_window, config.smooth_order);
    }
    if (config.smooth_rotations_window > 1)
      neck = flame::SmoothRotations(neck, config.smooth_rotations_window, config.smooth_order);
    c.seq.exp = exp.to(at::kFloat);
    c.seq.jaw = jaw.to(at::kFloat);
    c.seq.neck = neck.to(at::kFloat);
    c.seq.shape = shape.clone();
    c.seq.fps = kMotionFps;
    out.push_back(std::move(c));
  }
  if (out.size() > 1 || (out.size() == 1 && parts.size() > 1)) {
    for (size_t k = 0; k < out.size(); ++k) out[k].suffix = StrCat("_part", k + 1);
  }
  return out;
}

}  // namespace ethead::tracking
