// ethead ablate: the paper's ablation tables (Table ab1, Table scaleup), every
// row pre-trained, trained and evaluated over several seeds (train/ablate.h).
#include "ethead/train/ablate.h"

#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/args.h"
#include "ethead/core/logging.h"

namespace ethead::tools {

int AblateMain(int argc, char** argv) {
  train::AblateOptions o;
  ArgParser args(
      "ethead ablate",
      "ablate --table ab1|scaleup|<table.json> --data <train> --val <val> --test <test> "
      "--output <dir> [--av <cache>] [--seeds 3] [--tiny] [--device cpu|cuda] "
      "[--set generator.|mase.|latent.<key>=<value> ...]",
      "Regenerates one of the paper's ablation tables: for every row (configs/ablations/"
      "<table>/<row>.json) pre-trains MASE on --av (rows with a \"mase\" stage), exports its "
      "speech encoder, trains the latent space (rows with a \"latent\" stage), trains the "
      "generators once per seed, samples every --test clip and scores it (LVE, EVE, FDD, BA, "
      "FID_k and the smoothness ratios). Each stage runs in <output>/runs/<stage>-<hash>; a "
      "finished stage (done.json) is reused, an unfinished one resumes from its newest "
      "checkpoint, so re-running the same command continues a killed ablation. Writes "
      "<output>/table.md and table.json: mean ± std over the seeds beside the paper's "
      "3D-RAVDESS numbers. --tiny uses the rows' tiny configs (CPU minutes; docs/ethead.md).");
  args.AddString("table", &o.table, "ab1 | scaleup | a table .json", /*required=*/true);
  args.AddString("tables", &o.tables, "where ab1 / scaleup live (default configs/ablations)");
  args.AddString("data", &o.data, "training clips folder", /*required=*/true);
  args.AddString("val", &o.val, "validation clips folder", /*required=*/true);
  args.AddString("test", &o.test, "test clips folder (the table's numbers)", /*required=*/true);
  args.AddString("av", &o.av, "`ethead prep av` cache for MASE pre-training");
  args.AddString("output", &o.output, "ablation folder", /*required=*/true);
  args.AddString("runs", &o.runs,
                 "stage runs folder (default <output>/runs; share it between tables)");
  args.AddInt("seeds", &o.seeds, "generator seeds per row (default 3)");
  args.AddFlag("tiny", &o.tiny, "the rows' tiny configs");
  args.AddString("device", &o.device, "override every stage's train.device");
  args.AddCallback("set", "STAGE.KEY=VALUE",
                   "override a key of every row's stage config, e.g. --set "
                   "generator.train.steps=200 (repeatable)",
                   [&o](const std::string& v) { o.set.push_back(v); });
  args.SetEpilog(
      "examples:\n"
      "  ethead ablate --table ab1 --tiny --data synth/train --val synth/val --test synth/test \\\n"
      "      --av synth-av --seeds 3 --output ablate-ab1\n"
      "  ethead ablate --table scaleup --data ravdess/train --val ravdess/val \\\n"
      "      --test ravdess/test --av celebv-av --output ablate-scaleup --device cuda\n");
  if (!args.Parse(argc, argv)) return 0;
  const Json t = train::RunAblation(o);
  std::printf("table %s: %zu rows x %lld seeds -> %s/table.md, %s/table.json\n",
              t["table"].get<std::string>().c_str(), t["rows"].size(),
              static_cast<long long>(o.seeds), o.output.c_str(), o.output.c_str());
  return 0;
}

}  // namespace ethead::tools
