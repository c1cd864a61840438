// The one output policy of every command (docs/reliability.md, docs/io.md):
// a command creates or replaces only what ethead wrote (a folder it writes
// carries a marker file), never an output that is, holds or lies inside one
// of its inputs, and reads only regular files, walking input folders with
// each real folder once. io::AtomicDirectory (file_util.h) applies the same
// rule to the folder it replaces.
#ifndef ETHEAD_IO_OUTPUT_POLICY_H_
#define ETHEAD_IO_OUTPUT_POLICY_H_

#include <string>
#include <vector>

namespace ethead::io {

// The file that marks a folder as written by ethead (its content names the
// writer); folders holding it may be replaced or reused by later runs.
inline constexpr const char* kOutputMarker = ".ethead-output";

// Throws, naming `path`, unless it may become an output folder: absent, an
// empty writable folder, or a writable folder holding `marker`. A file, a
// special file or someone else's folder is refused. Makes nothing.
void CheckOutputFolder(const std::string& path, const std::string& marker = kOutputMarker);

// CheckOutputFolder(path), then makes the folder and writes kOutputMarker in
// it (`writer` names the command), so a later run may write there again.
void ClaimOutputFolder(const std::string& path, const std::string& writer);

// Throws, naming `path`, unless it may be written as an output file: not a
// folder or special file, and its folder (when it exists) is writable. An
// existing regular file named as an output is replaced atomically.
void CheckOutputFile(const std::string& path);

// Throws when the output `output` is one of `inputs` (same file, also through
// links), is a folder holding one of them, or lies inside an input folder.
void CheckNoAlias(const std::string& output, const std::vector<std::string>& inputs);

// The folder a command reading `input` (a file or a folder) writes into when
// given `output`: `output` when either is a folder or `output` ends in '/',
// else "" (one output file). What a tool claims before its first write.
std::string OutputFolderOf(const std::string& input, const std::string& output);

// Throws, naming `path`, unless it is a regular file (or a link to one): a
// folder, FIFO, socket or device is refused before anything opens it.
void CheckInputFile(const std::string& path);

// The regular files below `root` whose extension (lower-cased) is one of
// `extensions` (".wav"), sorted. Symlinked folders are followed, each real
// folder once, so a symlink loop ends the walk instead of repeating it. A
// matching name that is not a regular file (FIFO, device, socket) throws.
std::vector<std::string> ListFiles(const std::string& root,
                                   const std::vector<std::string>& extensions);

// The files whose presence says ethead wrote a folder: kOutputMarker and the
// files some writers always write (a checkpoint's state.json, a corpus's
// manifest.json, a feature cache's features.json). AtomicDirectory replaces
// an existing folder only when it is empty or holds one of them.
const std::vector<std::string>& OwnedFolderMarkers();

}  // namespace ethead::io

#endif  // ETHEAD_IO_OUTPUT_POLICY_H_
