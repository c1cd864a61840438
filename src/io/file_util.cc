#include "ethead/io/file_util.h"

#include <fcntl.h>
#include <stdio.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/io/output_policy.h"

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

const char* KindOf(fs::file_type t) {
  switch (t) {
    case fs::file_type::regular:
      return "a file";
    case fs::file_type::directory:
      return "a folder";
    case fs::file_type::fifo:
      return "a FIFO (named pipe)";
    case fs::file_type::socket:
      return "a socket";
    case fs::file_type::block:
      return "a block device";
    case fs::file_type::character:
      return "a character device";
    default:
      return "not a regular file";
  }
}

bool Writable(const std::string& dir) { return ::access(dir.c_str(), W_OK | X_OK) == 0; }

// The nearest existing folder at or above `path` (for "is it writable").
std::string ExistingAncestor(const std::string& path) {
  fs::path p = fs::absolute(path);
  std::error_code ec;
  while (!p.empty() && !fs::exists(p, ec) && p != p.root_path()) p = p.parent_path();
  return p.empty() ? "/" : p.string();
}

// Canonical form of a path that may not exist yet: symlinks and ".."
// resolved as far as the path exists.
fs::path Real(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  if (ec) p = fs::absolute(path);
  p = p.lexically_normal();
  if (!p.has_filename() && p.has_relative_path()) p = p.parent_path();  // "a/b/" -> "a/b"
  return p;
}

// Whether `inner` is `outer` or lies below it (both canonical).
bool Within(const fs::path& inner, const fs::path& outer) {
  auto i = inner.begin();
  for (auto o = outer.begin(); o != outer.end(); ++o, ++i) {
    if (o->empty()) continue;  // a trailing separator
    if (i == inner.end() || *i != *o) return false;
  }
  return true;
}

}  // namespace

const std::vector<std::string>& OwnedFolderMarkers() {
  static const std::vector<std::string> kMarkers = {kOutputMarker, "state.json", "manifest.json",
                                                    "features.json"};
  return kMarkers;
}

namespace {

void CheckOutputFolderOf(const std::string& path, const std::vector<std::string>& markers) {
  ETHEAD_CHECK(!path.empty(), "empty output folder name");
  std::error_code ec;
  const fs::file_status st = fs::symlink_status(path, ec);
  if (st.type() == fs::file_type::not_found) {
    const std::string parent = ExistingAncestor(path);
    ETHEAD_CHECK(fs::is_directory(parent, ec), "output folder '", path, "': '", parent,
                 "' is not a folder");
    ETHEAD_CHECK(Writable(parent), "output folder '", path, "': cannot create it, '", parent,
                 "' is not writable");
    return;
  }
  ETHEAD_CHECK(fs::is_directory(path, ec), "output folder '", path, "' exists and is ",
               KindOf(fs::status(path, ec).type()), "; refusing to replace it");
  ETHEAD_CHECK(Writable(path), "output folder '", path, "' is not writable");
  if (fs::is_empty(path, ec)) return;
  std::string names;
  for (const std::string& m : markers) {
    if (fs::exists(fs::path(path) / m, ec)) return;
    names += (names.empty() ? "" : " or ") + m;
  }
  ETHEAD_FAIL("output folder '", path, "' exists, is not empty and was not written by ethead (no ",
              names, " in it); refusing to replace or mix with its contents (choose a new folder)");
}

}  // namespace

void CheckOutputFolder(const std::string& path, const std::string& marker) {
  CheckOutputFolderOf(path, {marker});
}

void ClaimOutputFolder(const std::string& path, const std::string& writer) {
  const std::string marker = (fs::path(path) / kOutputMarker).string();
  std::error_code ec;
  if (fs::exists(marker, ec)) return;
  CheckOutputFolder(path);
  const bool made = !fs::exists(path, ec);
  MakeDirs(path);
  try {
    WriteFileAtomic(marker, writer + "\n");
  } catch (...) {
    if (made) fs::remove(path, ec);  // leave nothing behind (a full disk)
    throw;
  }
}

void CheckOutputFile(const std::string& path) {
  ETHEAD_CHECK(!path.empty(), "empty output file name");
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (st.type() == fs::file_type::not_found) {
    const std::string parent = ExistingAncestor(fs::path(path).parent_path().empty()
                                                    ? std::string(".")
                                                    : fs::path(path).parent_path().string());
    ETHEAD_CHECK(fs::is_directory(parent, ec), "output '", path, "': '", parent,
                 "' is not a folder");
    ETHEAD_CHECK(Writable(parent), "output '", path, "': cannot create it, '", parent,
                 "' is not writable");
    return;
  }
  ETHEAD_CHECK(st.type() == fs::file_type::regular, "output '", path, "' exists and is ",
               KindOf(st.type()), ", expected a file name");
  const fs::path parent = fs::path(path).parent_path();
  ETHEAD_CHECK(Writable(parent.empty() ? "." : parent.string()), "output '", path,
               "': its folder is not writable");
}

void CheckNoAlias(const std::string& output, const std::vector<std::string>& inputs) {
  const fs::path out = Real(output);
  std::error_code ec;
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    const fs::path real = Real(in);
    const bool same =
        fs::exists(output, ec) && fs::exists(in, ec) && fs::equivalent(output, in, ec);
    ETHEAD_CHECK(!same && out != real, "output '", output, "' is the input '", in,
                 "'; refusing to overwrite an input");
    ETHEAD_CHECK(!Within(real, out), "output '", output, "' holds the input '", in,
                 "'; refusing an output folder that contains an input");
    ETHEAD_CHECK(!(fs::is_directory(in, ec) && Within(out, real)), "output '", output,
                 "' lies inside the input folder '", in,
                 "'; choose an output outside it (a later run would read it as input)");
  }
}

std::string OutputFolderOf(const std::string& input, const std::string& output) {
  std::error_code ec;
  const bool folder = fs::is_directory(input, ec) || fs::is_directory(output, ec) ||
                      (!output.empty() && output.back() == '/');
  return folder ? output : std::string();
}

void CheckInputFile(const std::string& path) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  ETHEAD_CHECK(st.type() != fs::file_type::not_found, "'", path, "': no such file");
  ETHEAD_CHECK(st.type() == fs::file_type::regular, "'", path, "' is ", KindOf(st.type()),
               ", expected a regular file");
}

std::vector<std::string> ListFiles(const std::string& root,
                                   const std::vector<std::string>& extensions) {
  std::error_code ec;
  ETHEAD_CHECK(fs::is_directory(root, ec), "'", root, "' is not a folder");
  std::vector<std::string> files;
  std::set<fs::path> seen;  // canonical folders walked: a symlink loop is walked once
  std::vector<fs::path> todo{fs::path(root)};
  while (!todo.empty()) {
    const fs::path dir = todo.back();
    todo.pop_back();
    const fs::path real = fs::canonical(dir, ec);
    ETHEAD_CHECK(!ec, "folder '", dir.string(), "': ", ec.message());
    if (!seen.insert(real).second) continue;
    std::vector<fs::directory_entry> entries;
    for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec))
      entries.push_back(*it);
    ETHEAD_CHECK(!ec, "listing folder '", dir.string(), "': ", ec.message());
    std::sort(entries.begin(), entries.end(),
              [](const auto& a, const auto& b) { return a.path() > b.path(); });
    for (const auto& e : entries) {
      const fs::file_status st = e.status(ec);  // follows links
      if (ec) continue;                         // a dangling link
      if (st.type() == fs::file_type::directory) {
        todo.push_back(e.path());
        continue;
      }
      const std::string ext = LowerExtension(e.path().string());
      if (std::find(extensions.begin(), extensions.end(), ext) == extensions.end()) continue;
      ETHEAD_CHECK(st.type() == fs::file_type::regular, "'", e.path().string(), "' is ",
                   KindOf(st.type()), ", expected a regular file");
      files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

void MakeDirs(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  fs::create_directories(path, ec);
  ETHEAD_CHECK(!ec, "cannot create folder '", path, "': ", ec.message());
}

std::string ReadFile(const std::string& path) {
  CheckInputFile(path);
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
  // Only an empty folder or one ethead wrote is ever replaced.
  CheckOutputFolderOf(final_, OwnedFolderMarkers());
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
  WriteFileAtomic(Path(kOutputMarker), "ethead\n");
  // The folder may have been taken by someone else since the constructor.
  CheckOutputFolderOf(final_, OwnedFolderMarkers());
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

std::string LowerExtension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

}  // namespace ethead::io
