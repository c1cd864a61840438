#include "ethead/io/tensorboard.h"

#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "ethead/core/error.h"

namespace ethead::io {
namespace {

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? (c >> 1) ^ 0x82F63B78u : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  return table;
}

// Protocol-buffer wire format: a varint, a field key, and the field kinds
// Event, Summary and SessionLog use.
void Varint(std::string& out, uint64_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<char>((v & 0x7F) | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<char>(v));
}
void Key(std::string& out, int field, int wire) {
  Varint(out, static_cast<uint64_t>(field) << 3 | static_cast<uint64_t>(wire));
}
template <typename T>
void Fixed(std::string& out, int field, T value) {  // wire 1 (double) or 5 (float)
  Key(out, field, sizeof(T) == 8 ? 1 : 5);
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));  // little-endian hosts (x86-64, aarch64)
  out.append(bytes, sizeof(T));
}
void Bytes(std::string& out, int field, const std::string& bytes) {
  Key(out, field, 2);
  Varint(out, bytes.size());
  out += bytes;
}
void Int(std::string& out, int field, int64_t v) {
  Key(out, field, 0);
  Varint(out, static_cast<uint64_t>(v));
}

double WallTime() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

// Event {wall_time = 1, step = 2, file_version = 3, summary = 5, session_log = 7}.
std::string EventHead(int64_t step) {
  std::string e;
  Fixed<double>(e, 1, WallTime());
  if (step != 0) Int(e, 2, step);
  return e;
}

void Flatten(const std::string& tag, const Json& j, int64_t step, EventWriter& w) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) Flatten(tag + "/" + it.key(), *it, step, w);
  } else if (j.is_number()) {
    const double v = j.get<double>();
    if (std::isfinite(v)) w.AddScalar(tag, v, step);
  }
}

}  // namespace

uint32_t Crc32c(const void* data, size_t n) {
  const auto& t = CrcTable();
  const auto* p = static_cast<const unsigned char*>(data);
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = t[(c ^ p[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

uint32_t MaskedCrc32c(const void* data, size_t n) {
  const uint32_t c = Crc32c(data, n);
  return ((c >> 15) | (c << 17)) + 0xa282ead8u;
}

EventWriter::EventWriter(std::string dir) : dir_(std::move(dir)) {}

EventWriter::~EventWriter() {
  if (file_) std::fclose(file_);
}

void EventWriter::Write(const std::string& event) {
  if (!file_) {
    char host[256] = "localhost";
    gethostname(host, sizeof(host) - 1);
    // TensorBoard reads a folder's files in name order: a file named in the
    // same second as an earlier one (a quick resume) is named one second on.
    int64_t seconds = static_cast<int64_t>(WallTime());
    const std::string prefix = "events.out.tfevents.";
    std::error_code ec;
    for (const auto& e : std::filesystem::directory_iterator(dir_, ec)) {
      const std::string name = e.path().filename().string();
      if (name.compare(0, prefix.size(), prefix) != 0) continue;
      const int64_t earlier = std::strtoll(name.c_str() + prefix.size(), nullptr, 10);
      seconds = std::max(seconds, earlier + 1);
    }
    path_ = (std::filesystem::path(dir_) / ("events.out.tfevents." + std::to_string(seconds) + "." +
                                            host + "." + std::to_string(getpid()) + ".0"))
                .string();
    file_ = std::fopen(path_.c_str(), "ab");
    ETHEAD_CHECK(file_, "cannot create the TensorBoard event file '", path_,
                 "': ", std::strerror(errno));
    std::string first = EventHead(0);
    Bytes(first, 3, "brain.Event:2");
    Write(first);
  }
  char head[12];
  const uint64_t n = event.size();
  std::memcpy(head, &n, 8);
  const uint32_t head_crc = MaskedCrc32c(head, 8), data_crc = MaskedCrc32c(event.data(), n);
  std::memcpy(head + 8, &head_crc, 4);
  const bool ok = std::fwrite(head, 1, 12, file_) == 12 &&
                  std::fwrite(event.data(), 1, n, file_) == n &&
                  std::fwrite(&data_crc, 1, 4, file_) == 4 && std::fflush(file_) == 0;
  ETHEAD_CHECK(ok, "cannot write the TensorBoard event file '", path_, "': ", std::strerror(errno));
}

void EventWriter::AddScalar(const std::string& tag, double value, int64_t step) {
  std::string v, summary, e = EventHead(step);
  Bytes(v, 1, tag);
  Fixed<float>(v, 2, static_cast<float>(value));
  Bytes(summary, 1, v);
  Bytes(e, 5, summary);
  Write(e);
}

void EventWriter::AddRecord(const std::string& prefix, const Json& record) {
  if (!record.is_object() || !record.contains("step") || !record["step"].is_number_integer())
    return;
  const int64_t step = record["step"].get<int64_t>();
  for (auto it = record.begin(); it != record.end(); ++it)
    if (it.key() != "step" && it.key() != "type")
      Flatten(prefix + "/" + it.key(), *it, step, *this);
}

void EventWriter::SessionStart(int64_t step) {
  std::string log, e = EventHead(step);
  Int(log, 1, 1);  // SessionLog.status = START
  Bytes(e, 7, log);
  Write(e);
}

}  // namespace ethead::io
