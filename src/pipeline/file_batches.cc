#include "ethead/pipeline/file_batches.h"

#include <algorithm>
#include <utility>

#include "ethead/core/error.h"
#include "ethead/model/speech_features.h"

namespace ethead::pipeline {

std::vector<FileBatch> ShardBatches(size_t jobs, int64_t batch, int64_t rank, int64_t world) {
  ETHEAD_CHECK(batch >= 1, "batch must be >= 1, got ", batch);
  ETHEAD_CHECK(world >= 1 && rank >= 0 && rank < world, "rank ", rank, " of world ", world,
               ": need 0 <= rank < world");
  std::vector<FileBatch> mine;
  const size_t step = static_cast<size_t>(batch);
  for (size_t b = 0, j0 = 0; j0 < jobs; ++b, j0 += step)
    if (static_cast<int64_t>(b % static_cast<size_t>(world)) == rank)
      mine.push_back({j0, std::min(jobs, j0 + step)});
  return mine;
}

int64_t FilesIn(const std::vector<FileBatch>& batches) {
  int64_t n = 0;
  for (const FileBatch& b : batches) n += static_cast<int64_t>(b.end - b.begin);
  return n;
}

int64_t GenerateFiles(TalkingHead& head, const std::vector<FileJob>& jobs,
                      const std::vector<FileBatch>& batches, JobRunner& runner,
                      const std::function<void(const FileJob&, const InferenceResult&)>& write) {
  int64_t frames = 0;
  for (const FileBatch& batch : batches) {
    std::vector<Utterance> utts;
    std::vector<size_t> index;  // utts[k] is jobs[index[k]]
    for (size_t j = batch.begin; j < batch.end; ++j)
      runner.Run(
          jobs[j],
          [&] {
            Utterance u;
            u.samples = model::LoadUtterance(jobs[j].input);
            u.shape = ShapeBesideAudio(jobs[j].input);
            utts.push_back(std::move(u));
            index.push_back(j);
          },
          /*finished=*/false);
    if (utts.empty()) continue;
    const std::vector<InferenceResult> results = head.GenerateBatch(utts);
    for (size_t k = 0; k < results.size(); ++k)
      runner.Run(jobs[index[k]], [&] {
        write(jobs[index[k]], results[k]);
        frames += results[k].sequence.frames();
      });
  }
  return frames;
}

}  // namespace ethead::pipeline
