#include "ethead/io/file_util.h"

#include <fcntl.h>
#include <stdio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "ethead/core/error.h"

namespace fs = std::filesystem;

namespace ethead::io {
namespace {

std::string UniqueSuffix() {
  static thread_local std::mt19937_64 rng(std::random_device{}() ^ getpid());
  char buf[40];
  std::snprintf(buf, sizeof(buf), ".tmp-%d-%08llx", static_cast<int>(getpid()),
                static_cast<unsigned long long>(rng() & 0xffffffffu));
  return buf;
}

void FsyncPath(const std::string& path, bool directory) {
  int fd = ::open(path.c_str(), directory ? O_RDONLY | O_DIRECTORY : O_RDONLY);
  if (fd < 0) return;  // best effort: some file systems refuse
  ::fsync(fd);
  ::close(fd);
}

std::string ParentOf(const std::string& path) {
  auto p = fs::path(path).parent_path();
  return p.empty() ? "." : p.string();
}

}  // namespace

void MakeDirs(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  fs::create_directories(path, ec);
  ETHEAD_CHECK(!ec, "cannot create folder '", path, "': ", ec.message());
}

std::string ReadFile(const std::string& path) {
  std::error_code ec;
  ETHEAD_CHECK(fs::exists(path, ec), "'", path, "': no such file");
  ETHEAD_CHECK(!fs::is_directory(path, ec), "'", path, "': is a folder, expected a file");
  std::ifstream in(path, std::ios::binary);
  ETHEAD_CHECK(in, "'", path, "': cannot open: ", std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  ETHEAD_CHECK(!in.bad(), "'", path, "': read error");
  return ss.str();
}

void WriteAtomicWith(const std::string& path,
                     const std::function<void(const std::string&)>& write) {
  MakeDirs(ParentOf(path));
  const std::string tmp = path + UniqueSuffix();
  try {
    write(tmp);
    FsyncPath(tmp, false);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    int err = errno;
    std::remove(tmp.c_str());
    ETHEAD_FAIL("cannot move '", tmp, "' to '", path, "': ", std::strerror(err));
  }
  FsyncPath(ParentOf(path), true);
}

void WriteFileAtomic(const std::string& path, const std::string& bytes) {
  WriteAtomicWith(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    ETHEAD_CHECK(out, "cannot create '", tmp, "': ", std::strerror(errno));
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.close();
    ETHEAD_CHECK(out, "write to '", tmp, "' failed (disk full?)");
  });
}

AtomicDirectory::AtomicDirectory(std::string final_path) : final_(std::move(final_path)) {
  while (!final_.empty() && final_.back() == '/') final_.pop_back();
  ETHEAD_CHECK(!final_.empty(), "AtomicDirectory: empty folder name");
  MakeDirs(ParentOf(final_));
  tmp_ = final_ + UniqueSuffix();
  std::error_code ec;
  fs::create_directory(tmp_, ec);
  ETHEAD_CHECK(!ec, "cannot create folder '", tmp_, "': ", ec.message());
}

AtomicDirectory::~AtomicDirectory() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(tmp_, ec);
  }
}

std::string AtomicDirectory::Path(const std::string& name) const { return tmp_ + "/" + name; }

void AtomicDirectory::Commit() {
  ETHEAD_CHECK(!committed_, "AtomicDirectory '", final_, "' committed twice");
  for (const auto& entry : fs::directory_iterator(tmp_))
    if (entry.is_regular_file()) FsyncPath(entry.path().string(), false);
  FsyncPath(tmp_, true);
  std::error_code ec;
  if (fs::exists(final_, ec)) {
    // Swap atomically, then delete what used to be the final folder.
    if (renameat2(AT_FDCWD, tmp_.c_str(), AT_FDCWD, final_.c_str(), RENAME_EXCHANGE) == 0) {
      fs::remove_all(tmp_, ec);
    } else {
      // File systems without RENAME_EXCHANGE: move the old folder aside first.
      // A crash between the two renames leaves "<name>.old-*" and the complete
      // new folder under its temporary name, never a half-written one.
      ETHEAD_CHECK(errno == EINVAL || errno == ENOSYS || errno == ENOTSUP,
                   "cannot replace folder '", final_, "': ", std::strerror(errno));
      const std::string old = final_ + ".old" + UniqueSuffix();
      ETHEAD_CHECK(std::rename(final_.c_str(), old.c_str()) == 0, "cannot move '", final_,
                   "' aside: ", std::strerror(errno));
      ETHEAD_CHECK(std::rename(tmp_.c_str(), final_.c_str()) == 0, "cannot move '", tmp_, "' to '",
                   final_, "': ", std::strerror(errno));
      fs::remove_all(old, ec);
    }
  } else if (std::rename(tmp_.c_str(), final_.c_str()) != 0) {
    ETHEAD_FAIL("cannot move '", tmp_, "' to '", final_, "': ", std::strerror(errno));
  }
  committed_ = true;
  FsyncPath(ParentOf(final_), true);
}

}  // namespace ethead::io
