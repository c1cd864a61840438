// Shared by the libFuzzer harnesses (docs/fuzzing.md). A harness feeds one
// input to a reader; the reader may accept it or throw ethead::Error, and an
// Error must name the input (the file or origin the harness passed). Anything
// else is a finding and aborts, so that libFuzzer keeps the input: another
// exception type (c10::Error, std::bad_alloc, nlohmann's), an Error that does
// not say which file it is about, a crash or a sanitizer report.
#ifndef ETHEAD_FUZZ_FUZZ_UTIL_H_
#define ETHEAD_FUZZ_FUZZ_UTIL_H_

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <typeinfo>

#include "ethead/core/error.h"

namespace ethead::fuzz {

// Quiet logging, one intra-op thread (the harness, not LibTorch, is measured).
void Init();

// A path under $TMPDIR (default /tmp) owned by this process: "<tmp>/ethead-fuzz-<pid>-<name>".
std::string TempPath(const std::string& name);

// Replaces the file at `path` with `size` bytes of `data`.
void WriteFile(const std::string& path, const uint8_t* data, size_t size);

// Removes `path` recursively (the harnesses' own temporary files and folders).
void RemoveAll(const std::string& path);

// Adds up every byte of [data, data + size) in instrumented code, so that
// AddressSanitizer sees reads of memory a reader handed out (LibTorch itself
// is not instrumented).
uint64_t TouchBytes(const void* data, size_t size);

[[noreturn]] inline void Finding(const std::string& what) {
  std::fprintf(stderr, "\n==ethead-fuzz== FINDING: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

// Runs fn(); an ethead::Error whose message contains `must_name` is the
// expected outcome of bad input, everything else a finding.
template <typename Fn>
bool ExpectError(const std::string& must_name, Fn&& fn) {
  try {
    fn();
    return true;
  } catch (const ethead::Error& e) {
    const std::string what = e.what();
    if (what.find(must_name) == std::string::npos) {
      Finding("ethead::Error does not name '" + must_name + "': " + what);
    }
  } catch (const std::exception& e) {
    Finding(std::string("exception other than ethead::Error (") + typeid(e).name() +
            "): " + e.what());
  } catch (...) {
    Finding("exception of unknown type");
  }
  return false;
}

}  // namespace ethead::fuzz

#endif  // ETHEAD_FUZZ_FUZZ_UTIL_H_
