# Sourced by scripts/fuzz.sh and scripts/sanitize_test.sh: the one sanitizer build
# folder they share, its configuration, and the runtime options of the
# sanitizers (docs/fuzzing.md says why each is there).
SANITIZE_DIR=${SANITIZE_DIR:-build-sanitize}

# Configures $SANITIZE_DIR once: clang, -O1 with line tables (readable stack
# traces), ASan + UBSan + libFuzzer coverage on every target, static
# component libraries (no sanitizer runtime in shared objects).
ethead_configure_sanitize() {
  if [ -f "$SANITIZE_DIR/build.ninja" ]; then return; fi
  mkdir -p "$SANITIZE_DIR"
  local launcher=()
  if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
  cmake -S . -B "$SANITIZE_DIR" -G Ninja -DCMAKE_CXX_COMPILER=clang++ \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only" \
    -DBUILD_SHARED_LIBS=OFF -DETHEAD_FUZZ=ON -DETHEAD_BUILD_BENCHMARKS=OFF \
    -DETHEAD_WITH_OPENCV=OFF "${launcher[@]}" >"$SANITIZE_DIR/configure.log" 2>&1 ||
    { cat "$SANITIZE_DIR/configure.log" >&2; return 1; }
}

# Runtime options: every report ends the program with a non-zero exit and a
# symbolized stack.
export ASAN_OPTIONS=${ASAN_OPTIONS:-halt_on_error=1:detect_leaks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
