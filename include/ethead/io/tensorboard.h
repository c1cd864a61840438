// TensorBoard event files, written from the format's specification (no
// TensorFlow or protobuf library): TFRecord framing (uint64 length, its
// masked CRC-32C, the bytes, their masked CRC-32C; all little-endian) around
// `Event` protocol buffers (tensorflow/core/util/event.proto): the first
// holds file_version "brain.Event:2", then one per scalar, a `Summary` with
// one `Value` {tag, simple_value}. `tensorboard --logdir <runs folder>`
// shows every run folder that holds one as a run.
#ifndef ETHEAD_IO_TENSORBOARD_H_
#define ETHEAD_IO_TENSORBOARD_H_

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::io {

// CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), and the masked form
// TFRecord stores: ((crc >> 15) | (crc << 17)) + 0xa282ead8.
uint32_t Crc32c(const void* data, size_t n);
uint32_t MaskedCrc32c(const void* data, size_t n);

class EventWriter {
 public:
  // The file is created on the first write, as
  // <dir>/events.out.tfevents.<unix seconds>.<host>.<pid>.0 (TensorBoard's
  // naming; it reads a folder's files in name order, so the seconds are
  // made later than any earlier file's of `dir`).
  explicit EventWriter(std::string dir);
  ~EventWriter();
  EventWriter(const EventWriter&) = delete;
  EventWriter& operator=(const EventWriter&) = delete;

  // One scalar (stored as float32, as TensorBoard does) at `step`.
  void AddScalar(const std::string& tag, double value, int64_t step);
  // Every number of a log record as a scalar at record["step"]: the tag is
  // `prefix` + "/" + the key, nested objects joined with "/" ("val/lve");
  // "step", strings, booleans and non-finite numbers are left out.
  void AddRecord(const std::string& prefix, const Json& record);
  // A SessionLog START at `step`: TensorBoard drops what earlier files of
  // the folder hold at `step` and after (a run resumed from a checkpoint at
  // step - 1 writes its steps again).
  void SessionStart(int64_t step);
  // Flushed after every event (a kill leaves at most a cut last record,
  // which readers skip); the path once written, else "".
  const std::string& path() const { return path_; }

 private:
  void Write(const std::string& event);
  std::string dir_, path_;
  std::FILE* file_ = nullptr;
};

}  // namespace ethead::io

#endif  // ETHEAD_IO_TENSORBOARD_H_
