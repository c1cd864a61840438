#!/usr/bin/env bash
# Configures and builds ethead into build/ (CPU build on Debian's LibTorch).
# Extra arguments go to cmake's configure step, e.g. -DETHEAD_WITH_OPENCV=OFF.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build}
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release "$@"
cmake --build "$BUILD_DIR" --parallel "$(nproc)"
