// What made a run: written as <run>/provenance.json at every start (fresh or
// resumed; the starts in order) and as provenance.json into every checkpoint
// (the start that wrote it, with its step), printed by `ethead info
// --checkpoint`. One record:
//   {"command": "train" | "pretrain" | "train-latent",
//    "ethead": {"version", "commit"}, "libtorch", "cuda_runtime",
//    "device", "world_size", "host", "started" (UTC, ISO 8601),
//    "config_sha256": SHA-256 of the run's config.json text,
//    "inputs": {<name>: DataManifest(<path>)}}
// The data are identified by a manifest of names and sizes, not by their
// bytes (hashing 250 hours of video at every start would take longer than
// many runs): what DVC and the HF datasets library record for local files.
#ifndef ETHEAD_TRAIN_PROVENANCE_H_
#define ETHEAD_TRAIN_PROVENANCE_H_

#include <c10/core/Device.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::train {

// {"path", "files", "bytes", "manifest_sha256"}: the SHA-256 of the lines
// "<path relative to `path`>\t<size>\n" of every regular file below `path`
// (links followed, sorted by path), or of the one line "<name>\t<size>\n"
// when `path` is a file. Errors name `path`.
Json DataManifest(const std::string& path);

// The record of this start; `inputs` are (name, path) pairs, empty paths
// left out, a path that does not exist yet (a cache the run writes) recorded
// as {"path", "exists": false}.
Json MakeProvenance(const std::string& command, const Json& config, c10::Device device,
                    int64_t world, const std::vector<std::pair<std::string, std::string>>& inputs);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_PROVENANCE_H_
