// The paper's train / validation / test sets as folders the commands read:
// `ethead split` applies a protocol of data/protocols.h to clip folders and
// writes <output>/{train,val,test}/ as trees of symbolic links to the clips
// (each <clip>.npz and its audio), which `ethead train --data / --val`,
// `ethead infer --input` and `ethead eval --gt` take as they are, plus
// train.txt / val.txt / test.txt (one clip .npz path a line) and split.json.
#ifndef ETHEAD_DATA_SPLIT_SETS_H_
#define ETHEAD_DATA_SPLIT_SETS_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "ethead/data/protocols.h"

namespace ethead::data {

enum class SplitProtocol { kRavdess, kOutOfDomain };
// "ravdess" / "ood"; throws naming the bad value.
SplitProtocol ParseSplitProtocol(const std::string& name);

// Which dataset a clip name belongs to: "ravdess", "mead", "hdtf", or throws
// naming the clip (for the out-of-domain protocol).
std::string DatasetOfClip(const std::string& name);

// Clips per set, and per set by actor (RAVDESS "Actor_XX", MEAD subject,
// "HDTF") and by emotion ("-" for none).
struct SetCounts {
  int64_t clips = 0;
  std::map<std::string, int64_t> by_actor, by_emotion;
};
struct SplitSummary {
  std::map<std::string, SetCounts> sets;  // "train", "val", "test"
};

// Splits the clips of `data` (clip folders, data/motion_dataset.h's
// ListClips) under `protocol` and writes `output`. `output` is built beside
// its final place and moved there when complete; an existing one is replaced
// only when it is empty or holds exactly an earlier split (split.json and the
// sets), else an error naming what is in the way.
SplitSummary WriteSplit(SplitProtocol protocol, const std::vector<std::string>& data,
                        const std::string& output, const OutOfDomainConfig& config);

}  // namespace ethead::data

#endif  // ETHEAD_DATA_SPLIT_SETS_H_
