// Member-by-member reading of an .npz archive, for archives too large to read
// whole (the audio-visual cache's shards): the archive's directory is read on
// opening, each Read() inflates one member and checks its CRC-32.
#ifndef ETHEAD_IO_NPZ_READER_H_
#define ETHEAD_IO_NPZ_READER_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace ethead::io {

class NpzReader {
 public:
  // Throws naming the file when it is missing or not a zip archive.
  explicit NpzReader(const std::string& path);
  ~NpzReader();
  NpzReader(const NpzReader&) = delete;
  NpzReader& operator=(const NpzReader&) = delete;

  // Member names without the ".npy" suffix, sorted.
  std::vector<std::string> Names() const;
  bool Has(const std::string& name) const;
  // One member; errors name the file and the member (absent, truncated, bad
  // CRC-32, not a valid .npy image).
  at::Tensor Read(const std::string& name) const;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  void* zip_ = nullptr;                   // zip_t*
  std::map<std::string, int64_t> index_;  // name -> zip entry index
};

}  // namespace ethead::io

#endif  // ETHEAD_IO_NPZ_READER_H_
