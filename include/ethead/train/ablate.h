// The paper's ablation tables by one call (the facade behind `ethead ablate`,
// docs/ethead.md): Table ab1 (MASE variants, feature combinations, the ways
// MASE enters the generators) and Table scaleup (MASE pre-trained on three
// data sizes).
//
// A table file (configs/ablations/ab1.json, scaleup.json) lists its rows by
// section; each row is its own file (configs/ablations/<table>/<row>.json)
// naming up to three stages, each a config file (paths relative to the row
// file) with --set style overrides, and a tiny config for CPU runs:
//   "mase":      MASE pre-training (train::Pretrain) on the --av cache, or a
//                `data_fraction` of its clips; then the teacher's speech
//                encoder is exported (train::ExportSpeechEncoder)
//   "latent":    the speech–motion latent space (train::TrainLatent) against
//                that encoder, on --data
//   "generator": the talking-head generators (train::Train) on --data with
//                --val; the exported encoder and the latent run are filled in
//                (model.features.mase_encoder, output_supervision.latent)
// then the newest checkpoint is sampled on every --test clip and scored with
// the paper's metrics and the smoothness ratios (metrics below).
//
// Every stage runs in a folder named by a hash of what it depends on
// (<runs>/<stage>-<hash>[-s<seed>], <runs> = <output>/runs unless given), so rows that share a
// stage (the "Ours full" row appears in all three sections of ab1 and as "Large set" in scaleup)
// run it once, and a killed ablation resumes: a finished stage has done.json (written after its
// output was checked: the final step reached, the export's files, the metrics JSON), an unfinished
// one resumes from its newest checkpoint. Seeds vary the generators' training (train.seed) and
// their evaluation noise; MASE and the latent space are trained once per row
// (their configs' seeds).
#ifndef ETHEAD_TRAIN_ABLATE_H_
#define ETHEAD_TRAIN_ABLATE_H_

#include <ATen/core/Tensor.h>

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ethead/core/config.h"

namespace ethead::train {

struct AblationStage {
  std::string config;            // relative to the row file
  std::string tiny;              // the --tiny variant (relative to the row file)
  std::vector<std::string> set;  // "key=value" overrides of the config
  double data_fraction = 1.0;    // "mase" only: the share of the --av cache's clips
  template <typename V>
  void Fields(V& v) {
    v("config", config);
    v("tiny", tiny);
    v("set", set);
    v("data_fraction", data_fraction);
  }
  void Validate() const;
};

struct AblationRow {
  std::string label;  // the paper's row name ("Ours full")
  std::string paper;  // key of the paper's numbers (configs/ablations/paper_ravdess.json)
  std::string note;   // what the row changes, for the table
  std::optional<AblationStage> mase, latent;
  AblationStage generator;
  template <typename V>
  void Fields(V& v) {
    v("label", label);
    v("paper", paper);
    v("note", note);
    v("mase", mase);
    v("latent", latent);
    v("generator", generator);
  }
  void Validate() const;
};

struct AblationTableEntry {
  std::string section;  // "upper", "middle", "lower" (ab1) or "" (scaleup)
  std::string row;      // row file, relative to the table file
  template <typename V>
  void Fields(V& v) {
    v("section", section);
    v("row", row);
  }
};

struct AblationTable {
  std::string table;    // "ab1", "scaleup" (or another table's name, e.g. a weight sweep)
  std::string caption;  // the paper's caption, shortened
  std::string paper;    // the paper's numbers (relative to the table file)
  std::vector<AblationTableEntry> rows;
  template <typename V>
  void Fields(V& v) {
    v("table", table);
    v("caption", caption);
    v("paper", paper);
    v("rows", rows);
  }
  void Validate() const;
};

struct AblateOptions {
  std::string table;  // "ab1", "scaleup" (configs/ablations/<t>.json) or a table file
  std::string tables = "configs/ablations";  // where "ab1" / "scaleup" are looked up
  std::string data, val, test;               // 3D clip folders
  std::string av;                            // `ethead prep av` cache, for rows that pre-train MASE
  std::string output;                        // the ablation folder (table.md, table.json)
  std::string runs;  // the stage runs; "" = <output>/runs (share one between tables)
  int64_t seeds = 3;
  bool tiny = false;             // the rows' tiny configs
  std::vector<std::string> set;  // "generator.<key>=v", "mase.<key>=v", "latent.<key>=v"
  std::string device = "";       // "" = each config's own; else overrides train.device
  // Called with "mase", "latent" or "generator" before each stage that trains
  // (not for reused ones); tests use it to change files under a running table.
  std::function<void(const std::string& stage)> before_stage;
};

// Runs (or resumes) the table; writes <output>/table.md and table.json and
// returns table.json's content. Every argument is checked before any work.
Json RunAblation(const AblateOptions& options);

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_ABLATE_H_
