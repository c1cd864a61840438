#!/usr/bin/env bash
# Installs everything ethead needs to build, test and run on Debian 12, with
# apt, idempotently. Run as root (or with sudo available).
#   scripts/setup.sh            build + test dependencies
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake ninja-build pkg-config clang-format git
  # the sanitizer and fuzzing stage (scripts/sanitize_ci.sh): clang with its
  # ASan/UBSan/libFuzzer runtimes, llvm-symbolizer for readable stack traces
  clang libclang-rt-14-dev llvm
  # LibTorch 1.13 (CPU) and a fast BLAS: without OpenBLAS Debian's LibTorch
  # falls back to the reference BLAS and runs ~15x slower
  libtorch-dev libopenblas-dev
  # c10d's Gloo headers (distributed training on CPUs)
  libgloo-dev
  # component libraries
  libeigen3-dev libsndfile1-dev libsoxr-dev libfftw3-dev nlohmann-json3-dev
  libspdlog-dev libzip-dev zlib1g-dev libopencv-dev
  # the Haar cascade face detector of `ethead prep av --crop detector`
  opencv-data
  # OpenGL offscreen rendering for preview videos (EGL surfaceless / OSMesa)
  libegl-dev libegl-mesa0 libgl-dev libgles-dev libopengl-dev libosmesa6-dev
  # tests: GoogleTest, and the independent references run by /usr/bin/python3
  libgtest-dev python3 python3-numpy python3-scipy python3-torch python3-torchaudio
  python3-soundfile python3-yaml praat espeak-ng libespeak-ng-dev
  # optional at run time: muxing audio into previews, decoding video and AAC input, plots
  ffmpeg gnuplot-nox
  # the Blender test of the glTF and PC2 exports (flame.blender; docs/gltf.md)
  blender
  # `ethead view` pages and their tests: npm installs three.js and the Khronos
  # glTF validator (tools/web/package-lock.json); headless Chromium with its
  # software GL (SwiftShader) renders the page in the viewer test. npm comes
  # with NodeSource's nodejs (which conflicts with Debian's npm package), and
  # is installed apart below where Debian's nodejs lacks it.
  nodejs chromium
)

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "setup.sh: all ${#PACKAGES[@]} packages already installed"
else
  echo "setup.sh: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if ! command -v npm >/dev/null; then
  echo "setup.sh: installing npm (Debian's nodejs comes without it)"
  $SUDO apt-get install -y -qq --no-install-recommends npm
fi

# The JavaScript packages at the versions of tools/web/package-lock.json
# (three.js, vendored into `ethead view` pages at build time; gltf-validator,
# run by the tests). `npm ci` installs exactly the lock file, or fails.
web="$(cd "$(dirname "$0")/.." && pwd)/tools/web"
if (cd "$web" && node -e '
  const lock = require("./package-lock.json").packages;
  for (const [p, v] of Object.entries(lock))
    if (p && require("./" + p + "/package.json").version !== v.version) process.exit(1);
' 2>/dev/null); then
  echo "setup.sh: tools/web/node_modules is up to date"
else
  (cd "$web" && npm ci --no-audit --no-fund)
fi
