// What the three trainers' commands share (`ethead train`, `ethead pretrain`,
// `ethead train-latent`): the run folder's flags and the report of a run.
#ifndef ETHEAD_TOOLS_RUN_COMMAND_H_
#define ETHEAD_TOOLS_RUN_COMMAND_H_

#include <cstdio>

#include "ethead/core/args.h"
#include "ethead/train/loop.h"

namespace ethead::tools {

// --output, --resume, --distributed.
inline void AddRunOptions(ArgParser& args, train::RunOptions* o) {
  args.AddString("output", &o->output, "run folder", /*required=*/true);
  args.AddFlag("resume", &o->resume, "continue the run in --output from its newest checkpoint");
  args.AddFlag("distributed", &o->distributed,
               "data parallel over processes started by torchrun (RANK, WORLD_SIZE, LOCAL_RANK, "
               "MASTER_ADDR, MASTER_PORT); train.batch is the global batch "
               "(docs/distributed.md)");
}

// Rank 0 prints the steps run, the checkpoint and the last records.
inline int ReportRun(const train::RunResult& r) {
  if (r.rank != 0) return 0;
  std::printf("steps %lld -> %lld, checkpoint %s\n", static_cast<long long>(r.start_step),
              static_cast<long long>(r.final_step), r.checkpoint.c_str());
  if (!r.last_train.empty()) std::printf("last train record: %s\n", r.last_train.dump().c_str());
  if (!r.last_val.empty()) std::printf("last validation: %s\n", r.last_val.dump().c_str());
  return 0;
}

}  // namespace ethead::tools

#endif  // ETHEAD_TOOLS_RUN_COMMAND_H_
