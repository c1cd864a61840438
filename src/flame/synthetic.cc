#include "ethead/flame/synthetic.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <numeric>
#include <random>
#include <vector>

#include "ethead/core/error.h"
#include "ethead/core/random.h"
#include "ethead/io/file_util.h"

namespace ethead::flame {
namespace {

using Vec = std::array<double, 3>;
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Layout (matches the official vertex budget: a 3931-vertex head followed by
// two 546-vertex eyeballs, 3931..4476 left and 4477..5022 right).
constexpr int kCols = 60;       // columns around the head = vertices on the neck rim
constexpr int kRings = 62;      // rings below the top pole
constexpr int kMouthRing = 39;  // the lips close along this ring
constexpr int kSlitHalf = 4;    // slit columns -4..4, corners at -5 and 5
constexpr int kSlit = 2 * kSlitHalf + 1;
constexpr int kLoop = 2 * kSlit + 2;  // vertices around the open mouth
constexpr int kBagRings = 10;
constexpr int kEyeRings = 16, kEyeSegs = 34;
constexpr int kEyeVerts = 2 + kEyeRings * kEyeSegs;  // 546
constexpr int kGridStart = 1;
constexpr int kDupStart = kGridStart + kRings * kCols;  // 3721
constexpr int kBagStart = kDupStart + kSlit;            // 3730
constexpr int kCap = kBagStart + kBagRings * kLoop;     // 3930
constexpr int kHeadVerts = kCap + 1;                    // 3931
constexpr int kLeftEye = kHeadVerts, kRightEye = kHeadVerts + kEyeVerts;
constexpr int kVerts = kHeadVerts + 2 * kEyeVerts;
static_assert(kVerts == 5023, "FLAME has 5023 vertices");
constexpr double kEyeRadius = 0.0125;

Vec Add(Vec a, Vec b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
Vec Sub(Vec a, Vec b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Vec Mul(Vec a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
double Dot(Vec a, Vec b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec Cross(Vec a, Vec b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double Smooth(double x) {  // smoothstep of x clamped to [0, 1]
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}
double Lerp(double a, double b, double t) { return a + (b - a) * t; }
double Gauss2(double th, double ph, double th0, double ph0, double sth, double sph) {
  const double a = (th - th0) / sth, b = (ph - ph0) / sph;
  return std::exp(-0.5 * (a * a + b * b));
}
// Anisotropic Gaussian of p around c with per-axis widths s.
double Gauss3(Vec p, Vec c, Vec s) {
  double e = 0;
  for (int k = 0; k < 3; ++k) e += (p[k] - c[k]) * (p[k] - c[k]) / (s[k] * s[k]);
  return std::exp(-0.5 * e);
}
double EllipDist(Vec p, Vec c, Vec s) {
  double e = 0;
  for (int k = 0; k < 3; ++k) e += (p[k] - c[k]) * (p[k] - c[k]) / (s[k] * s[k]);
  return std::sqrt(e);
}

// Column angle: denser at the face (front, phi = 0) than at the back.
double ColumnPhi(int c) {
  double u = 2 * kPi * c / kCols;
  if (u > kPi) u -= 2 * kPi;
  return u - 0.45 * std::sin(u);
}

// Head surface at polar angle theta (0 = top, 180 deg = neck rim) and
// azimuth phi (0 = front, +x = subject's left): a skull ellipsoid that turns
// into a neck below the chin, plus facial relief along the horizontal normal.
Vec HeadPoint(double th, double ph) {
  const double td = th / kDeg, pd = ph / kDeg;
  const double yc = 0.02, cy = 0.115, as = 0.075, bs = 0.095;
  double y;
  if (td <= 120) {
    y = yc + cy * std::cos(th);
  } else {
    const double y120 = yc + cy * std::cos(120 * kDeg);
    y = y120 + (td - 120) / 60.0 * (-0.17 - y120);
  }
  const double st = std::sin(std::min(th, 120 * kDeg));
  const double neck = Smooth((td - 120) / 25.0);
  const double a = Lerp(as * st, 0.05, neck);
  const double bf = Lerp(bs * st, 0.055, Smooth((td - 122) / 28.0));
  const double bb = Lerp(bs * st, 0.05, neck);
  const double zc = Lerp(-0.01, -0.03, Smooth((td - 120) / 30.0));
  const double cp = std::cos(ph), sp = std::sin(ph);
  Vec p = {a * sp, y, zc + (cp >= 0 ? bf : bb) * cp};
  double relief = 0.014 * Gauss2(td, pd, 112, 0, 12, 30)       // muzzle
                  + 0.008 * Gauss2(td, pd, 129, 0, 5, 18)      // chin
                  + 0.022 * Gauss2(td, pd, 99, 0, 4, 7)        // nose tip
                  + 0.010 * Gauss2(td, pd, 91, 0, 7, 5)        // nose bridge
                  + 0.003 * Gauss2(td, pd, 110.5, 0, 1.8, 16)  // upper lip
                  + 0.003 * Gauss2(td, pd, 116, 0, 1.8, 15);   // lower lip
  for (double s : {-1.0, 1.0}) {
    relief += 0.006 * Gauss2(td, pd, 77, s * 26, 3, 14)     // brow ridges
              - 0.008 * Gauss2(td, pd, 83, s * 26, 5, 9)    // eye sockets
              + 0.006 * Gauss2(td, pd, 100, s * 38, 8, 12)  // cheeks
              + 0.012 * Gauss2(td, pd, 88, s * 90, 6, 4);   // ears
  }
  return Add(p, Mul(Vec{sp, 0, cp}, relief));
}

double RingTheta(int i) { return kPi * i / kRings; }

struct Builder {
  std::vector<Vec> v = std::vector<Vec>(kVerts);
  std::vector<std::array<int64_t, 3>> f;
  std::vector<double> w_jaw = std::vector<double>(kVerts, 0.0);
  std::vector<int> component = std::vector<int>(kVerts, 0);  // 0 head, 1 left eye, 2 right eye
  std::vector<double> phi = std::vector<double>(kVerts, 0.0);
  std::vector<int> ring = std::vector<int>(kVerts, 0);
  Vec eye_centre[2];
  Vec mouth_centre, corner[2];
  double mouth_half_width = 0;

  static int Grid(int i, int c) {
    return kGridStart + (i - 1) * kCols + ((c % kCols) + kCols) % kCols;
  }
  static bool InSlit(int c) {
    c = ((c % kCols) + kCols) % kCols;
    return c <= kSlitHalf || c >= kCols - kSlitHalf;
  }
  static int Dup(int c) {  // c in -4..4
    c = ((c % kCols) + kCols) % kCols;
    return kDupStart + (c <= kSlitHalf ? c + kSlitHalf : c - kCols + kSlitHalf);
  }

  void BuildHead() {
    v[0] = HeadPoint(0, 0);
    ring[0] = 0;
    for (int i = 1; i <= kRings; ++i)
      for (int c = 0; c < kCols; ++c) {
        const int id = Grid(i, c);
        v[id] = HeadPoint(RingTheta(i), ColumnPhi(c));
        phi[id] = ColumnPhi(c);
        ring[id] = i;
      }
    for (int c = -kSlitHalf; c <= kSlitHalf; ++c) {
      v[Dup(c)] = v[Grid(kMouthRing, c)];
      phi[Dup(c)] = ColumnPhi(c);
      ring[Dup(c)] = kMouthRing;
    }
    // Faces: top fan, then quads as (TL, BL, BR), (TL, BR, TR); the lower lip
    // row uses the duplicated vertices so that the lips can part.
    for (int c = 0; c < kCols; ++c) f.push_back({0, Grid(1, c), Grid(1, c + 1)});
    for (int i = 1; i < kRings; ++i)
      for (int c = 0; c < kCols; ++c) {
        int tl = Grid(i, c), tr = Grid(i, c + 1);
        if (i == kMouthRing) {
          if (InSlit(c)) tl = Dup(c);
          if (InSlit(c + 1)) tr = Dup(c + 1);
        }
        const int bl = Grid(i + 1, c), br = Grid(i + 1, c + 1);
        f.push_back({tl, bl, br});
        f.push_back({tl, br, tr});
      }
    // The mouth opening: left corner, upper lip, right corner, lower lip.
    std::vector<int> loop;
    loop.push_back(Grid(kMouthRing, -kSlitHalf - 1));
    for (int c = -kSlitHalf; c <= kSlitHalf; ++c) loop.push_back(Grid(kMouthRing, c));
    loop.push_back(Grid(kMouthRing, kSlitHalf + 1));
    for (int c = kSlitHalf; c >= -kSlitHalf; --c) loop.push_back(Dup(c));
    corner[0] = v[loop[0]];
    corner[1] = v[loop[kSlit + 1]];
    mouth_half_width = 0.5 * (corner[1][0] - corner[0][0]);
    mouth_centre = Mul(Add(corner[0], corner[1]), 0.5);
    mouth_centre[2] = v[Grid(kMouthRing, 0)][2];
    // The pocket behind the lips: rings that open up and go back, closed by
    // a cap; faces traverse the loop opposite to the skin faces beside it.
    const double depth = 0.045, height = 0.018;
    std::vector<double> sin_a(kLoop);
    for (int j = 0; j < kLoop; ++j) {
      const double x = std::clamp((v[loop[j]][0] - mouth_centre[0]) / mouth_half_width, -1.0, 1.0);
      const double a = std::acos(x);
      sin_a[j] = (j == 0 || j == kSlit + 1) ? 0.0 : (j <= kSlit ? std::sin(a) : -std::sin(a));
    }
    std::vector<int> prev = loop;
    for (int k = 1; k <= kBagRings; ++k) {
      const double s = static_cast<double>(k) / (kBagRings + 1);
      const double w = 1.0 - 0.35 * s * s;
      const double h = height * std::pow(std::sin(kPi * s), 0.6) + 0.002 * s;
      std::vector<int> cur(kLoop);
      for (int j = 0; j < kLoop; ++j) {
        const Vec q = v[loop[j]];
        const int id = kBagStart + (k - 1) * kLoop + j;
        v[id] = {mouth_centre[0] + w * (q[0] - mouth_centre[0]), mouth_centre[1] + h * sin_a[j],
                 q[2] - depth * s};
        w_jaw[id] = Smooth(0.5 - 1.5 * sin_a[j]);
        ring[id] = kMouthRing;
        cur[j] = id;
      }
      for (int j = 0; j < kLoop; ++j) {
        const int j1 = (j + 1) % kLoop;
        f.push_back({prev[j1], prev[j], cur[j]});
        f.push_back({prev[j1], cur[j], cur[j1]});
      }
      prev = cur;
    }
    v[kCap] = {mouth_centre[0], mouth_centre[1], mouth_centre[2] - depth};
    w_jaw[kCap] = 0.5;
    for (int j = 0; j < kLoop; ++j) f.push_back({prev[(j + 1) % kLoop], prev[j], kCap});
  }

  void BuildEye(int side) {  // side 0: left (+x), 1: right (-x)
    const double s = side == 0 ? 1.0 : -1.0;
    const double th = 83 * kDeg, ph = s * 26 * kDeg;
    const Vec surface = HeadPoint(th, ph);
    const Vec dir = {std::sin(ph), 0, std::cos(ph)};
    const Vec c = Sub(surface, Mul(dir, kEyeRadius - 0.0035));
    eye_centre[side] = c;
    const int base = side == 0 ? kLeftEye : kRightEye;
    v[base] = Add(c, Vec{0, 0, kEyeRadius});
    for (int r = 1; r <= kEyeRings; ++r)
      for (int g = 0; g < kEyeSegs; ++g) {
        const double b = kPi * r / (kEyeRings + 1), a = 2 * kPi * g / kEyeSegs;
        v[base + 1 + (r - 1) * kEyeSegs + g] =
            Add(c, Mul(Vec{std::sin(b) * std::cos(a), std::sin(b) * std::sin(a), std::cos(b)},
                       kEyeRadius));
      }
    v[base + kEyeVerts - 1] = Add(c, Vec{0, 0, -kEyeRadius});
    auto id = [&](int r, int g) {
      return base + 1 + (r - 1) * kEyeSegs + ((g % kEyeSegs) + kEyeSegs) % kEyeSegs;
    };
    for (int g = 0; g < kEyeSegs; ++g) f.push_back({base, id(1, g), id(1, g + 1)});
    for (int r = 1; r < kEyeRings; ++r)
      for (int g = 0; g < kEyeSegs; ++g) {
        f.push_back({id(r, g), id(r + 1, g), id(r + 1, g + 1)});
        f.push_back({id(r, g), id(r + 1, g + 1), id(r, g + 1)});
      }
    for (int g = 0; g < kEyeSegs; ++g)
      f.push_back({base + kEyeVerts - 1, id(kEyeRings, g + 1), id(kEyeRings, g)});
    for (int k = 0; k < kEyeVerts; ++k) component[base + k] = side + 1;
  }

  // Every component's faces point outwards (positive signed volume about
  // its centroid).
  void Orient() {
    for (int comp = 0; comp < 3; ++comp) {
      Vec centre = {0, 0, 0};
      int n = 0;
      for (int i = 0; i < kVerts; ++i)
        if (component[i] == comp) centre = Add(centre, v[i]), ++n;
      centre = Mul(centre, 1.0 / n);
      double vol = 0;
      for (const auto& t : f)
        if (component[t[0]] == comp)
          vol += Dot(Sub(v[t[0]], centre), Cross(Sub(v[t[1]], centre), Sub(v[t[2]], centre)));
      if (vol < 0)
        for (auto& t : f)
          if (component[t[0]] == comp) std::swap(t[1], t[2]);
    }
  }
};

// Min-norm affine weights over `candidates` whose combination is `target`.
std::vector<double> AffineWeights(const std::vector<Vec>& v, const std::vector<int>& candidates,
                                  Vec target) {
  const int64_t n = static_cast<int64_t>(candidates.size());
  at::Tensor c = at::empty({4, n}, at::kDouble);
  auto acc = c.accessor<double, 2>();
  for (int64_t k = 0; k < n; ++k) {
    for (int d = 0; d < 3; ++d) acc[d][k] = v[candidates[k]][d];
    acc[3][k] = 1.0;
  }
  at::Tensor b = at::tensor({target[0], target[1], target[2], 1.0}, at::kDouble);
  at::Tensor w = at::matmul(c.t(), at::linalg_solve(at::matmul(c, c.t()), b));
  std::vector<double> out(n);
  for (int64_t k = 0; k < n; ++k) out[k] = w[k].item<double>();
  return out;
}

class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream) : e_(MakeEngine(seed, stream)) {}
  double Uniform() { return static_cast<double>(e_() >> 11) * (1.0 / 9007199254740992.0); }
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  double Normal() {
    const double u1 = std::max(Uniform(), 1e-300), u2 = Uniform();
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * kPi * u2);
  }
  Vec UnitVec() {
    Vec u = {Normal(), Normal(), Normal()};
    return Mul(u, 1.0 / std::sqrt(Dot(u, u)));
  }

 private:
  std::mt19937_64 e_;
};

// Indices of the `count` vertices among `pool` with the smallest score.
at::Tensor Nearest(const std::vector<int>& pool, const std::function<double(int)>& score,
                   size_t count) {
  std::vector<std::pair<double, int>> s;
  for (int i : pool) s.push_back({score(i), i});
  count = std::min(count, s.size());
  std::partial_sort(s.begin(), s.begin() + count, s.end());
  std::vector<int64_t> idx;
  for (size_t k = 0; k < count; ++k) idx.push_back(s[k].second);
  std::sort(idx.begin(), idx.end());
  return at::tensor(idx, at::kLong);
}

// ------------------------------------------------------------------------
// The steps of MakeSyntheticFlame, in the order it runs them.

// Joints: root at the bottom of the neck, neck at its top, jaw near the
// temporomandibular joints (the eye joints sit at the eyeball centres). The
// skinning and the neck's pose correctives are placed relative to them.
constexpr Vec kRootJoint = {0, -0.15, -0.03};
constexpr Vec kNeckJoint = {0, -0.06, -0.025};
constexpr Vec kJawJoint = {0, -0.005, 0.0};

using SkinWeights = std::vector<std::array<double, 5>>;  // (V, joints)
using Dirs = std::vector<Vec>;                           // one offset per vertex

// The mesh: the head (with the mouth pocket) and both eyeballs, faces turned
// outwards. The layout constants are chosen to give FLAME's face count, which
// is checked here so that a changed constant cannot pass silently.
Builder BuildMesh() {
  Builder b;
  b.BuildHead();
  b.BuildEye(0);
  b.BuildEye(1);
  b.Orient();
  ETHEAD_CHECK(b.f.size() == 9976, "synthetic FLAME: built ", b.f.size(), " faces, not 9976");
  return b;
}

// J_regressor (5, V): the root, neck and jaw joints as min-norm affine
// combinations of two rings of vertices around them (so that shape changes
// move the joints with the surface, as in FLAME), and each eye joint as the
// mean of its eyeball's vertices.
std::vector<std::vector<double>> JointRegressor(const Builder& b) {
  const std::vector<Vec>& v = b.v;
  std::vector<std::vector<double>> jreg(5, std::vector<double>(kVerts, 0.0));
  auto ring_candidates = [&](std::initializer_list<int> rings) {
    std::vector<int> out;
    for (int i : rings)
      for (int c = 0; c < kCols; ++c) out.push_back(Builder::Grid(i, c));
    return out;
  };
  auto set_row = [&](int j, const std::vector<int>& cand, Vec target) {
    const auto w = AffineWeights(v, cand, target);
    for (size_t k = 0; k < cand.size(); ++k) jreg[j][cand[k]] += w[k];
  };
  set_row(0, ring_candidates({58, 61}), kRootJoint);
  set_row(1, ring_candidates({46, 50}), kNeckJoint);
  set_row(2, ring_candidates({33, 37}), kJawJoint);
  for (int side = 0; side < 2; ++side)
    for (int k = 0; k < kEyeVerts; ++k)
      jreg[3 + side][(side == 0 ? kLeftEye : kRightEye) + k] = 1.0 / kEyeVerts;
  return jreg;
}

// Skinning weights (V, 5): eyeballs rigidly on their eye joints; the head
// blends root (below the neck joint), jaw (the lower face below the mouth
// ring, fading towards the sides and the throat, and the lower half of the
// mouth pocket) and neck (the rest), so that rotating the jaw opens the lips.
SkinWeights SkinningWeights(const Builder& b) {
  const std::vector<Vec>& v = b.v;
  SkinWeights weights(kVerts);
  for (int i = 0; i < kVerts; ++i) {
    auto& w = weights[i];
    w = {0, 0, 0, 0, 0};
    if (b.component[i] != 0) {
      w[2 + b.component[i]] = 1.0;
      continue;
    }
    const double y = v[i][1];
    const double w_root = Smooth((kNeckJoint[1] - y) / 0.07);
    double jaw = 0;
    if (i >= kBagStart) {
      jaw = b.w_jaw[i];
    } else if (i > 0) {
      const int r = b.ring[i];
      const double lat = std::abs(b.phi[i]) / kDeg;
      double vert;
      if (i >= kDupStart) {
        vert = 1.0;
      } else if (Builder::InSlit((i - kGridStart) % kCols)) {
        vert = r > kMouthRing ? 1.0 : 0.0;
      } else {
        vert = Smooth((r - kMouthRing + 1) / 4.0);
      }
      jaw = vert * (1.0 - Smooth((lat - 50) / 35.0)) * (1.0 - Smooth((-0.075 - y) / 0.03));
    }
    jaw *= (1.0 - w_root);
    w[0] = w_root;
    w[2] = jaw;
    w[1] = 1.0 - w_root - jaw;
  }
  return weights;
}

// z of the face's front at mid-height (ring 30, the front column): brows,
// forehead and face regions are placed relative to it.
double FaceZ(const Builder& b) { return b.v[Builder::Grid(30, 0)][2]; }

// What the blend-shape directions are made of: displacement fields over the
// built mesh, turned into one offset per vertex. Eyeballs move rigidly with
// the field's value at their centre, so directions never deform them.
struct FieldContext {
  FieldContext(const Builder& builder, const SkinWeights& skin)
      : b(builder), weights(skin), mc(builder.mouth_centre), face_z(FaceZ(builder)) {}

  Dirs ToDirs(const std::function<Vec(const Vec&, int)>& fn) const {
    std::vector<Vec> d(kVerts);
    const Vec eye_d[2] = {fn(b.eye_centre[0], -1), fn(b.eye_centre[1], -1)};
    for (int i = 0; i < kVerts; ++i)
      d[i] = b.component[i] == 0 ? fn(b.v[i], i) : eye_d[b.component[i] - 1];
    return d;
  }
  // Jaw weight of vertex i (0 for the eye centres, i = -1): separates the
  // lips, the upper moving with the head and the lower with the jaw.
  double JawWeight(int i) const { return i < 0 ? 0.0 : weights[i][2]; }
  double UpperLip(const Vec& p, int i) const {
    return (1 - JawWeight(i)) * Gauss3(p, mc, lip_sigma);
  }
  double LowerLip(const Vec& p, int i) const { return JawWeight(i) * Gauss3(p, mc, lip_sigma); }
  double Brow(const Vec& p, double side_sign, Vec sigma) const {
    return Gauss3(p, Vec{side_sign * 0.033, 0.057, face_z - 0.01}, sigma);
  }
  // Mouth corners out and up, each side by its own amount.
  Dirs Smile(double left, double right) const {
    return ToDirs([&, left, right](const Vec& p, int) {
      Vec d = {0, 0, 0};
      for (int s = 0; s < 2; ++s) {
        const double g = Gauss3(p, b.corner[s], Vec{0.012, 0.01, 0.02}) * (s == 0 ? right : left);
        d = Add(d, Mul(Vec{s == 0 ? -0.003 : 0.003, 0.003, -0.0015}, g));
      }
      return d;
    });
  }

  const Builder& b;
  const SkinWeights& weights;
  const Vec mc;  // mouth centre
  const Vec lip_sigma = {0.028, 0.008, 0.02};
  const double face_z;
};

// Expression directions: the first ten ones a viewer can name (open lips,
// smiles, brows, pucker, ...), so that a preview of a coefficient shows what
// it does; the rest a few random smooth bumps on the face, decreasing in
// size like a PCA basis (random stream 1 of the seed).
std::vector<Dirs> ExpressionDirs(const FieldContext& ctx, uint64_t seed) {
  const Builder& b = ctx.b;
  const std::vector<Vec>& v = b.v;
  const Vec mc = ctx.mc;
  const double face_z = ctx.face_z;
  std::vector<Dirs> expr(100);
  expr[0] = ctx.ToDirs([&](const Vec& p, int i) {  // open lips
    return Add(Mul(Vec{0, -0.004, -0.001}, ctx.LowerLip(p, i)),
               Mul(Vec{0, 0.0012, 0}, ctx.UpperLip(p, i)));
  });
  expr[1] = ctx.Smile(1, 1);
  expr[2] = ctx.ToDirs([&](const Vec& p, int) {  // raise brows
    return Mul(Vec{0, 0.003, 0.0005},
               ctx.Brow(p, 1, {0.025, 0.012, 0.03}) + ctx.Brow(p, -1, {0.025, 0.012, 0.03}));
  });
  expr[3] = ctx.ToDirs([&](const Vec& p, int i) {  // pucker
    const double g = ctx.UpperLip(p, i) + ctx.LowerLip(p, i);
    return Mul(Vec{-0.004 * std::clamp((p[0] - mc[0]) / 0.025, -1.0, 1.0), 0, 0.004}, g);
  });
  expr[4] = ctx.ToDirs([&](const Vec& p, int) {  // frown: inner brows down and together
    Vec d = {0, 0, 0};
    for (double s : {-1.0, 1.0}) {
      const double g = Gauss3(p, Vec{s * 0.015, 0.052, face_z - 0.005}, Vec{0.012, 0.01, 0.03});
      d = Add(d, Mul(Vec{-s * 0.002, -0.002, 0}, g));
    }
    return d;
  });
  expr[5] = ctx.ToDirs([&](const Vec& p, int i) {  // press lips
    return Add(Mul(Vec{0, 0.0015, 0.001}, ctx.LowerLip(p, i)),
               Mul(Vec{0, -0.0008, 0.0005}, ctx.UpperLip(p, i)));
  });
  expr[6] = ctx.Smile(1, 0);
  expr[7] = ctx.Smile(0, 1);
  expr[8] = ctx.ToDirs([&](const Vec& p, int) {  // puff cheeks
    Vec d = {0, 0, 0};
    for (double s : {-1.0, 1.0}) {
      const double g = Gauss3(p, Vec{s * 0.045, -0.015, mc[2] - 0.03}, Vec{0.018, 0.018, 0.03});
      d = Add(d, Mul(Vec{s * 0.003, 0, 0.001}, g));
    }
    return d;
  });
  expr[9] = ctx.ToDirs([&](const Vec& p, int) {  // squint: lower lids up
    Vec d = {0, 0, 0};
    for (int s = 0; s < 2; ++s) {
      const Vec c = Add(b.eye_centre[s], Vec{0, -0.012, 0.008});
      d = Add(d, Mul(Vec{0, 0.0015, 0.0005}, Gauss3(p, c, Vec{0.015, 0.006, 0.015})));
    }
    return d;
  });
  Rng rng_e(seed, 1);
  const std::vector<int> face_pool = [&] {
    std::vector<int> out;
    for (int i = 25; i <= 45; ++i)
      for (int c = 0; c < kCols; ++c)
        if (std::abs(ColumnPhi(c)) < 60 * kDeg) out.push_back(Builder::Grid(i, c));
    return out;
  }();
  for (int k = 10; k < 100; ++k) {
    struct Bump {
      Vec c, dir;
      double sigma;
    };
    std::vector<Bump> bumps;
    const double amp = 0.0025 / (1.0 + (k - 10) / 15.0);
    for (int n = 0; n < 3; ++n) {
      const int at =
          face_pool[static_cast<size_t>(rng_e.Uniform() * face_pool.size()) % face_pool.size()];
      bumps.push_back({v[at], Mul(rng_e.UnitVec(), amp), rng_e.Uniform(0.01, 0.03)});
    }
    expr[k] = ctx.ToDirs([&](const Vec& p, int) {
      Vec d = {0, 0, 0};
      for (const auto& bu : bumps)
        d = Add(d, Mul(bu.dir, Gauss3(p, bu.c, Vec{bu.sigma, bu.sigma, bu.sigma})));
      return d;
    });
  }
  return expr;
}

// A random plane wave of displacements, amp · u · sin(w · p + psi): smooth
// over the head at the wave numbers drawn (10 to 40 per metre).
auto RandomField(Rng& rng, double amp) {
  const Vec u = rng.UnitVec();
  const Vec w = Mul(rng.UnitVec(), rng.Uniform(10, 40));
  const double psi = rng.Uniform(0, 2 * kPi);
  return [u, w, psi, amp](const Vec& p) { return Mul(u, amp * std::sin(Dot(w, p) + psi)); };
}

// Shape directions: ten named global changes first (size, width, height,
// depth, nose, jaw width, chin, forehead, eye spacing, lip fullness), then
// random low-frequency fields of decreasing amplitude (random stream 2).
std::vector<Dirs> ShapeDirs(const FieldContext& ctx, uint64_t seed) {
  const Builder& b = ctx.b;
  std::vector<Dirs> shape(300);
  const Vec head_c = {0, 0.0, -0.01};
  shape[0] = ctx.ToDirs([&](const Vec& p, int) { return Mul(Sub(p, head_c), 0.03); });
  shape[1] = ctx.ToDirs([&](const Vec& p, int) { return Vec{0.04 * p[0], 0, 0}; });
  shape[2] = ctx.ToDirs([&](const Vec& p, int) { return Vec{0, 0.03 * (p[1] - head_c[1]), 0}; });
  shape[3] = ctx.ToDirs([&](const Vec& p, int) { return Vec{0, 0, 0.03 * (p[2] - head_c[2])}; });
  const Vec nose_tip = HeadPoint(99 * kDeg, 0);
  shape[4] = ctx.ToDirs([&](const Vec& p, int) {
    return Mul(Vec{0, -0.001, 0.003}, Gauss3(p, nose_tip, Vec{0.012, 0.02, 0.02}));
  });
  shape[5] = ctx.ToDirs([&](const Vec& p, int i) {
    return Vec{0.06 * p[0] * ctx.JawWeight(i), 0, 0};
  });
  const Vec chin = HeadPoint(129 * kDeg, 0);
  shape[6] = ctx.ToDirs([&](const Vec& p, int) {
    return Mul(Vec{0, -0.001, 0.003}, Gauss3(p, chin, Vec{0.02, 0.012, 0.02}));
  });
  const Vec forehead = HeadPoint(60 * kDeg, 0);
  shape[7] = ctx.ToDirs([&](const Vec& p, int) {
    return Mul(Vec{0, 0, 0.003}, Gauss3(p, forehead, Vec{0.04, 0.025, 0.03}));
  });
  shape[8] = ctx.ToDirs([&](const Vec& p, int) {
    Vec d = {0, 0, 0};
    for (int s = 0; s < 2; ++s)
      d = Add(d, Mul(Vec{s == 0 ? 0.002 : -0.002, 0, 0},
                     Gauss3(p, b.eye_centre[s], Vec{0.02, 0.02, 0.03})));
    return d;
  });
  shape[9] = ctx.ToDirs([&](const Vec& p, int i) {
    return Add(Mul(Vec{0, 0.0015, 0.001}, ctx.UpperLip(p, i)),
               Mul(Vec{0, -0.0015, 0.001}, ctx.LowerLip(p, i)));
  });
  Rng rng_s(seed, 2);
  for (int k = 10; k < 300; ++k) {
    auto fn = RandomField(rng_s, 0.003 / (1.0 + (k - 10) / 20.0));
    shape[k] = ctx.ToDirs([&](const Vec& p, int) { return fn(p); });
  }
  return shape;
}

// Pose correctives (36 = 4 joints x 9 rotation-matrix entries): small smooth
// fields, the neck's around the neck, the jaw's on the jaw; none for the eyes,
// as in FLAME (random stream 3). The root has no correctives in FLAME's
// layout, so k / 9 + 1 is the joint.
std::vector<Dirs> PoseDirs(const Builder& b, const SkinWeights& weights, uint64_t seed) {
  const std::vector<Vec>& v = b.v;
  std::vector<Dirs> pose(36);
  Rng rng_p(seed, 3);
  for (int k = 0; k < 36; ++k) {
    const int joint = k / 9 + 1;
    auto fn = RandomField(rng_p, 0.002);
    pose[k] = std::vector<Vec>(kVerts, Vec{0, 0, 0});
    if (joint > 2) continue;
    for (int i = 0; i < kVerts; ++i) {
      if (b.component[i] != 0) continue;
      const double region =
          joint == 2 ? weights[i][2]
                     : (1 - weights[i][2]) *
                           std::exp(-0.5 * std::pow((v[i][1] - kNeckJoint[1]) / 0.04, 2));
      pose[k][i] = Mul(fn(v[i]), region);
    }
  }
  return pose;
}

// The arrays in the official layout and key names (float64 and int64, as
// convert_flame.py writes them), so that FlameModel loads this like the real
// model: shapedirs holds the 300 shape then the 100 expression directions.
io::TensorMap ModelArrays(const Builder& b, const std::vector<std::vector<double>>& jreg,
                          const SkinWeights& weights, const std::vector<Dirs>& shape,
                          const std::vector<Dirs>& expr, const std::vector<Dirs>& pose) {
  io::TensorMap model;
  auto vec_tensor = [](const std::vector<Vec>& a) {
    at::Tensor t = at::empty({static_cast<int64_t>(a.size()), 3}, at::kDouble);
    auto acc = t.accessor<double, 2>();
    for (size_t i = 0; i < a.size(); ++i)
      for (int d = 0; d < 3; ++d) acc[i][d] = a[i][d];
    return t;
  };
  auto dirs_tensor = [&](const std::vector<std::vector<Vec>>& dirs) {
    std::vector<at::Tensor> cols;
    for (const auto& d : dirs) cols.push_back(vec_tensor(d));
    return at::stack(cols, -1);  // (V, 3, K)
  };
  model["v_template"] = vec_tensor(b.v);
  std::vector<std::vector<Vec>> all = shape;
  all.insert(all.end(), expr.begin(), expr.end());
  model["shapedirs"] = dirs_tensor(all);
  model["posedirs"] = dirs_tensor(pose);
  at::Tensor jr = at::empty({5, kVerts}, at::kDouble);
  at::Tensor wt = at::empty({kVerts, 5}, at::kDouble);
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < kVerts; ++i) {
      jr[j][i] = jreg[j][i];
      wt[i][j] = weights[i][j];
    }
  model["J_regressor"] = jr;
  model["weights"] = wt;
  model["kintree_table"] = at::tensor({-1, 0, 1, 1, 1, 0, 1, 2, 3, 4}, at::kLong).reshape({2, 5});
  at::Tensor f = at::empty({static_cast<int64_t>(b.f.size()), 3}, at::kLong);
  auto fa = f.accessor<int64_t, 2>();
  for (size_t k = 0; k < b.f.size(); ++k)
    for (int d = 0; d < 3; ++d) fa[k][d] = b.f[k][d];
  model["f"] = f;
  return model;
}

// The vertex regions that losses and metrics select (lips, eyes, nose, ...):
// the vertices nearest to landmarks, as many as the official masks hold, so
// that region-weighted numbers on this model are on the real model's scale;
// scalp, neck and boundary by the mesh structure. `v_template` (V, 3) splits
// the eye region into its left and right halves.
std::map<std::string, at::Tensor> Regions(const Builder& b, const SkinWeights& weights,
                                          const at::Tensor& v_template) {
  const std::vector<Vec>& v = b.v;
  const Vec mc = b.mouth_centre;
  const double face_z = FaceZ(b);
  const Vec nose_tip = HeadPoint(99 * kDeg, 0);
  std::vector<int> head, head_front;
  for (int i = 0; i < kHeadVerts; ++i) {
    head.push_back(i);
    if (v[i][2] > -0.01) head_front.push_back(i);
  }
  std::map<std::string, at::Tensor> r;
  std::vector<int> lips_pool;
  for (int i : head)
    if (v[i][2] > mc[2] - 0.02) lips_pool.push_back(i);
  r["lips"] = Nearest(
      lips_pool,
      [&](int i) {
        return EllipDist(v[i], mc, {0.03, 0.011, 0.02});
      },
      254);
  r["nose"] = Nearest(
      head_front,
      [&](int i) {
        return EllipDist(v[i], Add(nose_tip, Vec{0, 0.008, -0.012}), {0.017, 0.025, 0.02});
      },
      379);
  auto eye_score = [&](int i) {
    return std::min(EllipDist(v[i], b.eye_centre[0], {0.025, 0.018, 0.03}),
                    EllipDist(v[i], b.eye_centre[1], {0.025, 0.018, 0.03}));
  };
  at::Tensor eye_region = Nearest(head_front, eye_score, 751);
  r["eye_region"] = eye_region;
  const at::Tensor eye_x = v_template.index_select(0, eye_region).select(1, 0);
  r["left_eye_region"] = at::masked_select(eye_region, eye_x > 0);
  r["right_eye_region"] = at::masked_select(eye_region, eye_x <= 0);
  r["forehead"] = Nearest(
      head_front,
      [&](int i) {
        return EllipDist(v[i], Vec{0, 0.07, face_z}, {0.045, 0.02, 0.04});
      },
      133);
  r["face"] = Nearest(
      head_front,
      [&](int i) {
        return EllipDist(v[i], Vec{0, 0.005, face_z}, {0.06, 0.075, 0.05});
      },
      1787);
  std::vector<int> scalp, neck, boundary;
  for (int i : head) {
    if (i >= kDupStart) continue;
    const double lat = std::abs(b.phi[i]) / kDeg;
    if (b.ring[i] <= 20 || (lat > 110 && b.ring[i] <= 40)) scalp.push_back(i);
    if (v[i][1] < -0.07 && weights[i][2] < 0.1) neck.push_back(i);
    if (b.ring[i] == kRings) boundary.push_back(i);
  }
  auto as_tensor = [](const std::vector<int>& a) {
    return at::tensor(std::vector<int64_t>(a.begin(), a.end()), at::kLong);
  };
  r["scalp"] = as_tensor(scalp);
  r["neck"] = as_tensor(neck);
  r["boundary"] = as_tensor(boundary);
  for (int s = 0; s < 2; ++s) {
    const Vec ear = HeadPoint(88 * kDeg, (s == 0 ? 90 : -90) * kDeg);
    r[s == 0 ? "left_ear" : "right_ear"] = Nearest(
        head,
        [&](int i) {
          return EllipDist(v[i], ear, {0.02, 0.03, 0.02});
        },
        220);
    r[s == 0 ? "left_eyeball" : "right_eyeball"] = at::arange(
        s == 0 ? kLeftEye : kRightEye, (s == 0 ? kLeftEye : kRightEye) + kEyeVerts, at::kLong);
  }
  return r;
}

}  // namespace

SyntheticFlame MakeSyntheticFlame(uint64_t seed) {
  const Builder b = BuildMesh();
  const std::vector<std::vector<double>> jreg = JointRegressor(b);
  const SkinWeights weights = SkinningWeights(b);
  // The directions are fields over the mesh that read the skinning (the jaw
  // weight splits the lips), so they come after it.
  const FieldContext ctx(b, weights);
  const std::vector<Dirs> expr = ExpressionDirs(ctx, seed);
  const std::vector<Dirs> shape = ShapeDirs(ctx, seed);
  const std::vector<Dirs> pose = PoseDirs(b, weights, seed);
  SyntheticFlame out;
  out.model = ModelArrays(b, jreg, weights, shape, expr, pose);
  out.regions = Regions(b, weights, out.model["v_template"]);
  return out;
}

void WriteSyntheticFlame(const std::string& dir, uint64_t seed) {
  SyntheticFlame s = MakeSyntheticFlame(seed);
  io::MakeDirs(dir);
  io::WriteNpz(dir + "/model.npz", s.model);
  io::WriteNpz(dir + "/regions.npz", io::TensorMap(s.regions.begin(), s.regions.end()));
}

}  // namespace ethead::flame
