#!/usr/bin/env bash
# The CUDA build host (Ubuntu 24.04 with a PyTorch install, offline) lacks the
# C/C++ libraries ethead needs besides LibTorch. This script vendors them from
# Debian 12 packages into third_party/vendor/ (ignored by git):
#
#   scripts/vendor_gpu_deps.sh download   # here, on a Debian 12 machine with apt
#   scripts/vendor_gpu_deps.sh unpack     # there: unpacks the .debs into
#                                       # third_party/vendor/usr (dpkg -x only)
#
# Then configure with -DETHEAD_VENDOR_DIR=third_party/vendor (docs/gpu.md).
# Only libraries are vendored: the C library, libstdc++ and the compiler come
# from the host. OpenCV is not vendored (too many dependencies); the CUDA build
# uses -DETHEAD_WITH_OPENCV=OFF.
set -euo pipefail
cd "$(dirname "$0")/.."
VENDOR=third_party/vendor

PACKAGES=(
  # decoding: libsndfile and the codecs it links
  libsndfile1 libsndfile1-dev libflac12 libogg0 libvorbis0a libvorbisenc2 libopus0
  libmpg123-0 libmp3lame0
  # resampling
  libsoxr0 libsoxr-dev
  # .npz archives: libzip and what Debian's build of it links
  libzip4 libzip-dev libbz2-1.0 liblzma5 libzstd1 zlib1g libgnutls30 libnettle8 libhogweed6
  libp11-kit0 libtasn1-6 libidn2-0 libunistring2 libgmp10 libffi8
  # FFT (single precision is what ethead links)
  libfftw3-dev libfftw3-single3 libfftw3-double3 libfftw3-long3 libfftw3-quad3
  # header-only or small C++ libraries
  nlohmann-json3-dev libeigen3-dev libspdlog-dev libspdlog1.10 libfmt-dev libfmt9 libgtest-dev
)

case "${1:-}" in
  download)
    mkdir -p "$VENDOR/debs"
    (cd "$VENDOR/debs" && apt-get download "${PACKAGES[@]}")
    du -sh "$VENDOR/debs"
    ;;
  unpack)
    ls "$VENDOR"/debs/*.deb >/dev/null 2>&1 || {
      echo "vendor_gpu_deps.sh: no .deb files in $VENDOR/debs: run 'download' first" >&2
      exit 1
    }
    for deb in "$VENDOR"/debs/*.deb; do dpkg -x "$deb" "$VENDOR"; done
    echo "vendor_gpu_deps.sh: unpacked $(ls "$VENDOR"/debs/*.deb | wc -l) packages into $VENDOR/usr"
    ;;
  *)
    echo "usage: $0 download|unpack" >&2
    exit 2
    ;;
esac
