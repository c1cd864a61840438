// Small file helpers shared by the writers: whole-file reads, atomic writes
// (temporary file in the same folder, fsync, rename) and folders that appear
// complete or not at all.
#ifndef ETHEAD_IO_FILE_UTIL_H_
#define ETHEAD_IO_FILE_UTIL_H_

#include <functional>
#include <string>
#include <vector>

namespace ethead::io {

// Whole file as bytes; throws naming the file when it cannot be read.
std::string ReadFile(const std::string& path);

// Writes `bytes` to `path` through a temporary file and rename(2), so readers
// see the old file or the new one, never half of one. Parent folders are made.
void WriteFileAtomic(const std::string& path, const std::string& bytes);

// Calls write(tmp_path) and renames tmp_path to `path` once it returns; the
// temporary is removed if write throws. For writers that need a file name.
void WriteAtomicWith(const std::string& path,
                     const std::function<void(const std::string& tmp_path)>& write);

// A folder built under a temporary name beside its final place and moved there
// by Commit(): an existing folder of that name is swapped out atomically
// (renameat2 RENAME_EXCHANGE) and deleted. Without Commit() the temporary
// folder is removed on destruction, so a killed writer leaves only a
// "<name>.tmp-*" folder, never a half-written final one.
class AtomicDirectory {
 public:
  explicit AtomicDirectory(std::string final_path);
  ~AtomicDirectory();
  AtomicDirectory(const AtomicDirectory&) = delete;
  AtomicDirectory& operator=(const AtomicDirectory&) = delete;

  // Path of `name` inside the temporary folder.
  std::string Path(const std::string& name) const;
  const std::string& temp_path() const { return tmp_; }
  void Commit();

 private:
  std::string final_, tmp_;
  bool committed_ = false;
};

// Makes `path` and its parents; throws naming it on failure.
void MakeDirs(const std::string& path);

// The extension of `path`'s file name in lower case, with its dot (".wav"),
// or "" for none: "Take.WAV" -> ".wav".
std::string LowerExtension(const std::string& path);

}  // namespace ethead::io

#endif  // ETHEAD_IO_FILE_UTIL_H_
