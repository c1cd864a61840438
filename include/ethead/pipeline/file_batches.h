// Generating many audio files (`ethead infer` over a folder): the files in
// batches of options.batch, shared out over processes, each file loaded with
// the subject's shape beside it, sampled with its batch, and handed to the
// caller to write; a file that fails is reported through the JobRunner and
// the others go on.
#ifndef ETHEAD_PIPELINE_FILE_BATCHES_H_
#define ETHEAD_PIPELINE_FILE_BATCHES_H_

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "ethead/core/jobs.h"
#include "ethead/pipeline/talking_head.h"

namespace ethead::pipeline {

// Files [begin, end) of a job list.
struct FileBatch {
  size_t begin = 0, end = 0;
};

// The batches of `jobs` files (`batch` files each, in order) that process
// `rank` of `world` generates: batch b is process b mod world's, so that each
// file gets the batch, seeds and bytes one process would give it.
std::vector<FileBatch> ShardBatches(size_t jobs, int64_t batch, int64_t rank = 0,
                                    int64_t world = 1);
// How many files `batches` hold.
int64_t FilesIn(const std::vector<FileBatch>& batches);

// Generates the files of `batches`: each file's audio (model::LoadUtterance)
// and the shape beside it (ShapeBesideAudio) are read in runner.Run, so a
// file that does not load is reported and left out of its batch; the rest of
// the batch is sampled together (TalkingHead::GenerateBatch) and
// write(job, result) runs for each file in runner.Run. Returns the frames
// written.
int64_t GenerateFiles(TalkingHead& head, const std::vector<FileJob>& jobs,
                      const std::vector<FileBatch>& batches, JobRunner& runner,
                      const std::function<void(const FileJob&, const InferenceResult&)>& write);

}  // namespace ethead::pipeline

#endif  // ETHEAD_PIPELINE_FILE_BATCHES_H_
