#!/usr/bin/env bash
# The CUDA build (docs/gpu.md): LibTorch 2.x from the PyTorch install on the
# GPU host, the other libraries vendored by scripts/vendor_gpu_deps.sh.
#   scripts/gpu_build.sh [--test]      builds into build-cuda/ (and runs ctest)
#   TARGETS="ethead pipeline_test" scripts/gpu_build.sh    builds only those targets
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
BUILD_DIR=${BUILD_DIR:-build-cuda}
[ -d third_party/vendor/usr ] || scripts/vendor_gpu_deps.sh unpack
TORCH_PREFIX=$("$PY" -c 'import torch; print(torch.utils.cmake_prefix_path)')
# shellcheck disable=SC2086
cmake -S . -B "$BUILD_DIR" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$TORCH_PREFIX" \
  -DETHEAD_VENDOR_DIR=third_party/vendor \
  -DETHEAD_WITH_OPENCV=OFF \
  -DETHEAD_PYTHON="$(command -v "$PY")" \
  -DTORCH_CUDA_ARCH_LIST=9.0 -DCMAKE_CUDA_ARCHITECTURES=90 ${CMAKE_EXTRA:-}
# shellcheck disable=SC2086
cmake --build "$BUILD_DIR" --parallel "$(nproc)" ${TARGETS:+--target $TARGETS} -- -k 0  # every error at once
if [ "${1:-}" = "--test" ]; then
  ctest --test-dir "$BUILD_DIR" --output-on-failure --parallel 8 --timeout 600
fi
