// GCC 12 at -O3 reports ResolveConfig<RunConfig>'s default-constructed
// `defaults` (core/config.h) as maybe used uninitialised once inlined here: a
// false positive (the object is fully constructed; no other caller warns).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include "ethead/train/ablate.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "ethead/av/av_cache.h"
#include "ethead/core/device.h"
#include "ethead/core/error.h"
#include "ethead/core/logging.h"
#include "ethead/core/progress.h"
#include "ethead/core/sha256.h"
#include "ethead/data/motion_dataset.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/latent/latent_space.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/train/export_encoder.h"
#include "ethead/train/latent_train.h"
#include "ethead/train/pretrain.h"
#include "ethead/train/trainer.h"

namespace ethead::train {
namespace fs = std::filesystem;

void AblationStage::Validate() const {
  ETHEAD_CHECK(!config.empty(), "config: a stage names its config file");
  ETHEAD_CHECK(data_fraction > 0 && data_fraction <= 1, "data_fraction: must be in (0, 1], got ",
               data_fraction);
}

void AblationRow::Validate() const {
  ETHEAD_CHECK(!label.empty(), "label: a row needs its label");
  ETHEAD_CHECK(!latent || mase,
               "latent: a latent space is trained against the row's MASE "
               "encoder, but the row has no \"mase\" stage");
}

void AblationTable::Validate() const {
  ETHEAD_CHECK(!table.empty(), "table: a table needs its name (\"ab1\", \"scaleup\", ...)");
  ETHEAD_CHECK(!rows.empty(), "rows: a table needs rows");
}

namespace {

std::string Hash(const std::string& s) { return Sha256(s).substr(0, 16); }

bool Done(const fs::path& run) { return fs::exists(run / "done.json"); }

void MarkDone(const fs::path& run, Json record) {
  record["finished"] = true;
  io::WriteFileAtomic((run / "done.json").string(), record.dump(2) + "\n");
}

bool HasCheckpoint(const fs::path& run) {
  return fs::is_directory(run / "checkpoints") && !io::ListCheckpoints(run.string()).empty();
}

// Splits the ablation's --set by stage prefix.
std::map<std::string, std::vector<std::string>> StageSets(const std::vector<std::string>& sets) {
  std::map<std::string, std::vector<std::string>> out;
  for (const auto& s : sets) {
    const auto dot = s.find('.');
    const std::string stage = dot == std::string::npos ? "" : s.substr(0, dot);
    ETHEAD_CHECK(stage == "generator" || stage == "mase" || stage == "latent", "--set '", s,
                 "': the key must start with generator., mase. or latent.");
    out[stage].push_back(s.substr(dot + 1));
  }
  return out;
}

struct Paths {
  fs::path table_file, row_dir;
};

std::string StageFile(const AblationStage& st, const fs::path& row_file, bool tiny,
                      const std::string& what) {
  const std::string name = tiny && !st.tiny.empty() ? st.tiny : st.config;
  const fs::path p = row_file.parent_path() / name;
  ETHEAD_CHECK(fs::is_regular_file(p), "row '", row_file.string(), "' key '", what, ".",
               tiny && !st.tiny.empty() ? "tiny" : "config", "': no file '", p.string(), "'");
  return p.lexically_normal().string();
}

std::vector<std::string> Concat(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// A subset of an AV cache: the clips of every k-th position of the
// name-sorted list (k = 1 / fraction, at least one clip), with the shards
// hard-linked (or copied) into the new folder.
std::string AvSubset(const std::string& av, double fraction, const fs::path& out) {
  if (fraction >= 1.0) return av;
  const fs::path dir = out / ("av-" + Hash(fs::absolute(av).string() + std::to_string(fraction)));
  if (fs::exists(dir / "index.json")) return dir.string();
  const std::string index_file = (fs::path(av) / "index.json").string();
  Json index = LoadJsonFile(index_file);
  const Json& clips = index["clips"];
  std::vector<std::pair<std::string, size_t>> names;
  for (size_t i = 0; i < clips.size(); ++i) names.emplace_back(clips[i]["name"], i);
  std::sort(names.begin(), names.end());
  const auto keep_n = std::max<size_t>(1, std::llround(names.size() * fraction));
  Json kept = Json::array();
  std::map<std::string, int64_t> per_shard;
  for (size_t k = 0; k < keep_n; ++k) {
    const Json& c = clips[names[k * names.size() / keep_n].second];
    kept.push_back(c);
    ++per_shard[c["shard"].get<std::string>()];
  }
  Json shards = Json::array();
  io::AtomicDirectory tmp(dir.string());
  for (const Json& s : index["shards"]) {
    const std::string file = s["file"];
    if (!per_shard.count(file)) continue;
    Json e = s;
    e["clips"] = per_shard[file];
    shards.push_back(e);
    const fs::path dst = tmp.Path(file);
    fs::create_directories(dst.parent_path());
    std::error_code ec;
    fs::create_hard_link(fs::path(av) / file, dst, ec);
    if (ec) fs::copy_file(fs::path(av) / file, dst);
  }
  index["clips"] = kept;
  index["shards"] = shards;
  io::WriteFileAtomic(tmp.Path("index.json"), index.dump(2) + "\n");
  tmp.Commit();
  spdlog::info("ablate: {} of {} clips of '{}' in '{}'", keep_n, names.size(), av, dir.string());
  return dir.string();
}

// The newest checkpoint of a generator run on every --test clip: the paper's
// metrics and the smoothness ratios, as test_metrics.json.
Json EvaluateRun(const fs::path& run, const std::string& test, const std::string& test_cache,
                 const RunConfig& cfg, uint64_t seed) {
  const std::string ckpt = io::ResolveCheckpoint(run.string());
  const c10::Device dev = ParseDevice(cfg.train.device);
  model::TalkingHeadModel model = model::TalkingHeadModel::Load(ckpt, dev);
  const auto featurizer = model.MakeFeaturizer(cfg.train.device);
  data::LoadOptions lo;
  lo.cache = test_cache;
  std::vector<data::MotionClip> clips = data::LoadClips(test, *featurizer, lo);
  data::NormaliseFeatures(model.stats().To(c10::Device(c10::kCPU)), clips);
  const flame::FlameModel flame_model = cfg.model.flame.LoadModel();
  const flame::FlameRegions regions = cfg.model.flame.LoadRegions(flame_model.num_vertices());
  // EvaluateModel's seeds are seed + first clip of each batch, as before.
  const metrics::MetricsReport report =
      EvaluateModel(model, clips, cfg.train.val_sampler, seed * 100003, cfg.train.val_batch,
                    flame_model, regions, cfg.metrics);
  Json j = report.ToJson();
  j["smoothness"] = report.SmoothnessJson();
  j["checkpoint"] = ckpt;
  j["sampler"] = ToJson(cfg.train.val_sampler);
  j["clips"] = clips.size();
  return j;
}

Json UnitsJson() {
  Json u = Json::object();
  for (const auto& [k, unit] : metrics::DisplayUnits()) u[k] = unit;
  return u;
}

std::string Fixed(double v, int digits = 3) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

class Ablation {
 public:
  explicit Ablation(AblateOptions o) : o_(std::move(o)) {}
  Json Go();

 private:
  void CheckArguments();
  std::string Mase(const AblationRow& row, const fs::path& row_file);  // -> export folder
  std::string Latent(const AblationRow& row, const fs::path& row_file, const std::string& enc);
  Json Generator(const AblationRow& row, const fs::path& row_file, const std::string& enc,
                 const std::string& latent_run, int64_t seed);
  std::string FeatureCache(const model::SpeechFeatureConfig& features, const std::string& device,
                           const std::string& root, const std::string& which);
  Json Summarise(const std::vector<Json>& rows);
  // Every table, row and config file is read once, by CheckArguments; later
  // stages use these copies, so editing (or a `git pull` of) configs/ while an
  // ablation runs cannot change or break it. <output>/inputs.json keeps them.
  const Json& Input(const std::string& path);
  template <typename T>
  T Resolve(const std::string& file, const std::vector<std::string>& sets) {
    const T defaults{};
    return ResolveConfigJson<T>(Input(file), file, sets, defaults);
  }

  AblateOptions o_;
  std::map<std::string, Json> inputs_;
  bool inputs_read_ = false;
  fs::path table_file_, out_, runs_;
  AblationTable table_;
  std::map<std::string, std::vector<std::string>> sets_;
  Json paper_ = Json::object();
  std::chrono::steady_clock::time_point t0_;
  int64_t units_total_ = 0, units_done_ = 0;
  double unit_seconds_ = 0;
};

const Json& Ablation::Input(const std::string& path) {
  const std::string key = fs::path(path).lexically_normal().string();
  auto it = inputs_.find(key);
  if (it != inputs_.end()) return it->second;
  ETHEAD_CHECK(!inputs_read_, "ablate: '", key, "' was not read before the first stage");
  return inputs_.emplace(key, LoadJsonFile(key)).first->second;
}

void Ablation::CheckArguments() {
  table_file_ = o_.table;
  // A bare name ("ab1", "scaleup", "sweep_lambda_emo") is a table of --tables.
  if (o_.table.find('/') == std::string::npos && fs::path(o_.table).extension() != ".json")
    table_file_ = fs::path(o_.tables) / (o_.table + ".json");
  ETHEAD_CHECK(fs::is_regular_file(table_file_), "--table '", o_.table, "': no table file '",
               table_file_.string(), "' (ab1, scaleup or a table .json)");
  table_ = WithContext("table '" + table_file_.string() + "'",
                       [&] { return FromJson<AblationTable>(Input(table_file_.string())); });
  for (const auto& [name, folder] : std::vector<std::pair<const char*, const std::string*>>{
           {"--data", &o_.data}, {"--val", &o_.val}, {"--test", &o_.test}}) {
    ETHEAD_CHECK(!folder->empty(), name, ": required");
    ETHEAD_CHECK(fs::is_directory(*folder), name, " '", *folder, "' is not a folder");
    data::ListClips(*folder);  // throws naming the folder when it holds no clip
  }
  ETHEAD_CHECK(o_.seeds >= 1 && o_.seeds <= 100, "--seeds ", o_.seeds, " is outside [1, 100]");
  ETHEAD_CHECK(!o_.output.empty(), "--output: required");
  sets_ = StageSets(o_.set);
  if (!table_.paper.empty()) {
    const fs::path p = table_file_.parent_path() / table_.paper;
    ETHEAD_CHECK(fs::is_regular_file(p), "table '", table_file_.string(),
                 "' key 'paper': no file '", p.string(), "'");
    paper_ = Input(p.string());
  }
  // Every row, stage file and config resolves before any work.
  bool needs_av = false;
  for (const auto& e : table_.rows) {
    const fs::path rf = table_file_.parent_path() / e.row;
    ETHEAD_CHECK(fs::is_regular_file(rf), "table '", table_file_.string(), "': no row file '",
                 rf.string(), "'");
    const AblationRow row = WithContext("row '" + rf.string() + "'",
                                        [&] { return FromJson<AblationRow>(Input(rf.string())); });
    if (row.mase) {
      needs_av = true;
      Resolve<PretrainConfig>(StageFile(*row.mase, rf, o_.tiny, "mase"),
                              Concat(row.mase->set, sets_["mase"]));
    }
    if (row.latent)
      Resolve<LatentTrainConfig>(StageFile(*row.latent, rf, o_.tiny, "latent"),
                                 Concat(row.latent->set, sets_["latent"]));
    // The generator config is resolved with stand-ins for the folders the
    // earlier stages make (the real ones are filled in at run time).
    std::vector<std::string> g = Concat(row.generator.set, sets_["generator"]);
    if (row.mase) g.push_back("model.features.mase_encoder=<export>");
    if (row.latent) g.push_back("output_supervision.latent=<latent run>");
    Resolve<RunConfig>(StageFile(row.generator, rf, o_.tiny, "generator"), g);
  }
  if (needs_av) {
    ETHEAD_CHECK(!o_.av.empty(),
                 "--av: the table's rows pre-train MASE and need an "
                 "`ethead prep av` cache");
    av::AvCache::Open(o_.av);  // validates the index and shards
  }
  io::CheckNoAlias(o_.output, {o_.data, o_.val, o_.test});
  if (!o_.av.empty()) io::CheckNoAlias(o_.output, {o_.av});
  io::ClaimOutputFolder(o_.output, "ethead ablate");
  out_ = o_.output;
  runs_ = o_.runs.empty() ? out_ / "runs" : fs::path(o_.runs);
  if (!o_.runs.empty()) {
    io::CheckNoAlias(o_.runs, {o_.data, o_.val, o_.test});
    io::ClaimOutputFolder(o_.runs, "ethead ablate");
  }
  inputs_read_ = true;
  Json inputs = Json::object();
  for (const auto& [path, j] : inputs_) inputs[path] = j;
  io::WriteFileAtomic((out_ / "inputs.json").string(), inputs.dump(1) + "\n");
}

std::string Ablation::Mase(const AblationRow& row, const fs::path& rf) {
  PretrainConfig cfg = Resolve<PretrainConfig>(StageFile(*row.mase, rf, o_.tiny, "mase"),
                                               Concat(row.mase->set, sets_["mase"]));
  if (!o_.device.empty()) cfg.train.device = o_.device;
  const std::string av = AvSubset(o_.av, row.mase->data_fraction, runs_);
  const fs::path run = runs_ / ("mase-" + Hash(ToJson(cfg).dump() + fs::absolute(av).string()));
  const fs::path exp = run / "export";
  if (Done(run)) return exp.string();
  spdlog::info("ablate: [{}] MASE pre-training -> '{}'", row.label, run.string());
  PretrainOptions po;
  po.data = av;
  po.output = run.string();
  po.resume = HasCheckpoint(run);
  if (o_.before_stage) o_.before_stage("mase");
  const RunResult r = Pretrain(cfg, po);
  ETHEAD_CHECK(r.final_step == cfg.train.steps && !r.checkpoint.empty(), "ablate: MASE run '",
               run.string(), "' stopped at step ", r.final_step, " of ", cfg.train.steps);
  const ExportedEncoder e = ExportSpeechEncoder(run.string(), "", exp.string());
  ETHEAD_CHECK(
      fs::is_regular_file(exp / "model.safetensors") && fs::is_regular_file(exp / "config.json"),
      "ablate: the export '", exp.string(), "' is incomplete");
  MarkDone(run, {{"stage", "mase"},
                 {"steps", r.final_step},
                 {"export", exp.string()},
                 {"dim", e.dim},
                 {"fingerprint", mase::EncoderFingerprint(exp.string())}});
  return exp.string();
}

std::string Ablation::Latent(const AblationRow& row, const fs::path& rf, const std::string& enc) {
  LatentTrainConfig cfg = Resolve<LatentTrainConfig>(StageFile(*row.latent, rf, o_.tiny, "latent"),
                                                     Concat(row.latent->set, sets_["latent"]));
  if (!o_.device.empty()) cfg.train.device = o_.device;
  const std::string fp = mase::EncoderFingerprint(enc);
  const fs::path run =
      runs_ / ("latent-" + Hash(ToJson(cfg).dump() + fp + fs::absolute(o_.data).string()));
  if (Done(run)) return run.string();
  spdlog::info("ablate: [{}] latent space -> '{}'", row.label, run.string());
  LatentTrainOptions lo;
  lo.encoder = enc;
  lo.data = o_.data;
  // No held-out retrieval here (docs/latent.md has those figures): it needs
  // at least val_candidates windows, more than a small --val may hold.
  lo.output = run.string();
  lo.resume = HasCheckpoint(run);
  if (o_.before_stage) o_.before_stage("latent");
  const RunResult r = TrainLatent(cfg, lo);
  ETHEAD_CHECK(r.final_step == cfg.train.steps && !r.checkpoint.empty(), "ablate: latent run '",
               run.string(), "' stopped at step ", r.final_step, " of ", cfg.train.steps);
  MarkDone(run, {{"stage", "latent"},
                 {"steps", r.final_step},
                 {"checkpoint", r.checkpoint},
                 {"encoder", fp},
                 {"val", r.last_val}});
  return run.string();
}

std::string Ablation::FeatureCache(const model::SpeechFeatureConfig& features,
                                   const std::string& device, const std::string& root,
                                   const std::string& which) {
  // The features of a config are the same for every seed and row that shares it.
  model::SpeechFeaturizer featurizer(features, device);
  const fs::path dir =
      runs_ / "features" /
      (which + "-" + Hash(ToJson(featurizer.config()).dump() + fs::absolute(root).string()));
  if (!fs::exists(dir / "features.json")) {
    fs::create_directories(dir.parent_path());
    data::WriteFeatureCache(root, dir.string(), featurizer);
  }
  return dir.string();
}

Json Ablation::Generator(const AblationRow& row, const fs::path& rf, const std::string& enc,
                         const std::string& latent_run, int64_t seed) {
  std::vector<std::string> sets = Concat(row.generator.set, sets_["generator"]);
  if (!enc.empty()) sets.push_back("model.features.mase_encoder=" + enc);
  if (!latent_run.empty()) sets.push_back("output_supervision.latent=" + latent_run);
  sets.push_back("train.seed=" + std::to_string(seed));
  if (!o_.device.empty()) sets.push_back("train.device=" + o_.device);
  const RunConfig cfg =
      Resolve<RunConfig>(StageFile(row.generator, rf, o_.tiny, "generator"), sets);
  const std::string key = ToJson(cfg).dump() + fs::absolute(o_.data).string() +
                          fs::absolute(o_.val).string() + fs::absolute(o_.test).string();
  const fs::path run = runs_ / ("gen-" + Hash(key) + "-s" + std::to_string(seed));
  const fs::path metrics_file = run / "test_metrics.json";
  if (Done(run)) return LoadJsonFile(metrics_file.string());
  // Frozen sources: the features are computed once per feature config and
  // shared (seeds, rows); fine-tuned backbones compute them in the loop, and
  // the test clips then go through the checkpoint's tuned backbones.
  const std::string dev = cfg.train.device;
  const bool frozen = cfg.train.backbones == "frozen";
  std::string train_cache, val_cache, test_cache;
  if (frozen) {
    train_cache = FeatureCache(cfg.model.features, dev, o_.data, "train");
    val_cache = FeatureCache(cfg.model.features, dev, o_.val, "val");
    test_cache = FeatureCache(cfg.model.features, dev, o_.test, "test");
  }
  if (!fs::exists(metrics_file)) {
    spdlog::info("ablate: [{}] generators, seed {} -> '{}'", row.label, seed, run.string());
    TrainOptions to;
    to.data = o_.data;
    to.val = o_.val;
    to.cache = train_cache;
    to.val_cache = val_cache;
    to.output = run.string();
    to.resume = HasCheckpoint(run);
    if (o_.before_stage) o_.before_stage("generator");
    const RunResult r = Train(cfg, to);
    ETHEAD_CHECK(r.final_step == cfg.train.steps && !r.checkpoint.empty(), "ablate: run '",
                 run.string(), "' stopped at step ", r.final_step, " of ", cfg.train.steps);
    const Json m = EvaluateRun(run, o_.test, test_cache, cfg, static_cast<uint64_t>(seed));
    io::WriteFileAtomic(metrics_file.string(), m.dump(2) + "\n");
  }
  const Json m = LoadJsonFile(metrics_file.string());
  ETHEAD_CHECK(m.contains("all") && m.contains("smoothness"), "ablate: '", metrics_file.string(),
               "' is not a metrics report");
  MarkDone(run, {{"stage", "generator"}, {"seed", seed}, {"metrics", metrics_file.string()}});
  return m;
}

Json Ablation::Summarise(const std::vector<Json>& rows) {
  Json t = {{"table", table_.table}, {"caption", table_.caption},
            {"seeds", o_.seeds},     {"tiny", o_.tiny},
            {"data", o_.data},       {"val", o_.val},
            {"test", o_.test},       {"av", o_.av},
            {"units", UnitsJson()},  {"paper_source", paper_.value("source", "")},
            {"rows", rows}};
  return t;
}

Json Ablation::Go() {
  CheckArguments();
  t0_ = std::chrono::steady_clock::now();
  fs::create_directories(runs_);
  struct Loaded {
    AblationTableEntry entry;
    AblationRow row;
    fs::path file;
  };
  std::vector<Loaded> rows;
  for (const auto& e : table_.rows) {
    const fs::path rf = table_file_.parent_path() / e.row;
    rows.push_back({e, FromJson<AblationRow>(Input(rf.string())), rf});
  }
  units_total_ = static_cast<int64_t>(rows.size()) * o_.seeds;
  std::vector<Json> out_rows;
  bool any_tiny_sources = false;
  for (size_t i = 0; i < rows.size(); ++i) {
    const auto& [entry, row, rf] = rows[i];
    std::string enc, latent_run;
    if (row.mase) enc = Mase(row, rf);
    if (row.latent) latent_run = Latent(row, rf, enc);
    std::vector<Json> per_seed;
    for (int64_t s = 0; s < o_.seeds; ++s) {
      const auto u0 = std::chrono::steady_clock::now();
      per_seed.push_back(Generator(row, rf, enc, latent_run, s));
      ++units_done_;
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - u0).count();
      const double elapsed =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
      const double eta = elapsed / units_done_ * (units_total_ - units_done_);
      spdlog::info("ablate: row {}/{} '{}' seed {} done ({:.0f} s); {}/{} runs, elapsed {}, ETA {}",
                   i + 1, rows.size(), row.label, s, secs, units_done_, units_total_,
                   Progress::FormatDuration(elapsed), Progress::FormatDuration(eta));
    }
    // mean ± std (population over the seeds, as the paper's "± std") of each metric.
    Json r = {{"section", entry.section},
              {"label", row.label},
              {"note", row.note},
              {"paper_key", row.paper},
              {"seeds", per_seed.size()}};
    Json metrics = Json::object();
    auto stat = [&](const std::vector<double>& xs) {
      double m = 0, ss = 0;
      for (double x : xs) m += x;
      m /= xs.size();
      for (double x : xs) ss += (x - m) * (x - m);
      return Json{{"mean", m},
                  {"std", xs.size() > 1 ? std::sqrt(ss / (xs.size() - 1)) : 0.0},
                  {"values", xs}};
    };
    for (const auto& [k, unit] : metrics::DisplayUnits()) {
      std::vector<double> xs;
      for (const auto& m : per_seed)
        if (m["all"].contains(k) && m["all"][k].is_number())
          xs.push_back(m["all"][k].get<double>() / unit);
      if (!xs.empty()) metrics[k] = stat(xs);
    }
    for (const char* k : {"face_ratio", "head_ratio"}) {
      std::vector<double> xs;
      for (const auto& m : per_seed) xs.push_back(m["smoothness"][k].get<double>());
      metrics[k] = stat(xs);
    }
    r["metrics"] = metrics;
    if (paper_.contains("rows") && paper_["rows"].contains(row.paper))
      r["paper"] = paper_["rows"][row.paper];
    // The sources the row's generators actually used.
    const RunConfig cfg =
        Resolve<RunConfig>(StageFile(row.generator, rf, o_.tiny, "generator"), [&] {
          std::vector<std::string> g = Concat(row.generator.set, sets_["generator"]);
          if (!enc.empty()) g.push_back("model.features.mase_encoder=" + enc);
          if (!latent_run.empty()) g.push_back("output_supervision.latent=" + latent_run);
          return g;
        }());
    const auto& f = cfg.model.features;
    r["sources"] = {{"content", f.content},
                    {"emotion", f.emotion},
                    {"enhancement", f.enhancement},
                    {"lambda_emo", cfg.output_supervision.lambda_emo}};
    any_tiny_sources = any_tiny_sources || f.content == "mel" || f.emotion == "prosody";
    out_rows.push_back(r);
  }
  Json t = Summarise(out_rows);
  t["stand_in_sources"] = any_tiny_sources;
  // table.md in the paper's layout.
  std::string md = "# Table " + table_.table + " (" + table_.caption + ")\n\n";
  if (any_tiny_sources)
    md +=
        "Speech sources: \"mel\" (4 stacked log-Mel frames) stands in for WavLM and "
        "\"prosody\" (19 F0/energy/voicing values a frame) for emotion2vec: the published "
        "weights are not on this machine. Row labels keep the paper's names.\n\n";
  md += "Mean ± std over " + std::to_string(o_.seeds) +
        " seeds (generator training and sampling); the paper's 3D-RAVDESS numbers in "
        "parentheses (" +
        paper_.value("source", std::string("the paper")) + ").\n\n";
  md +=
      "| Method | LVE (×1e-5) ↓ | EVE (×1e-6) ↓ | FDD (×1e-7) ↓ | BA (×1e-1) ↑ | "
      "FID_k (×1e-2) ↓ | face acc. ratio | head acc. ratio |\n"
      "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n";
  std::string section;
  for (const auto& r : out_rows) {
    if (r["section"].get<std::string>() != section) {
      section = r["section"].get<std::string>();
      if (!section.empty()) md += "| *" + section + "* | | | | | | | |\n";
    }
    md += "| " + r["label"].get<std::string>();
    for (const auto& [k, unit] : metrics::DisplayUnits()) {
      md += " | ";
      if (r["metrics"].contains(k))
        md += Fixed(r["metrics"][k]["mean"].get<double>()) + " ± " +
              Fixed(r["metrics"][k]["std"].get<double>());
      else
        md += "–";
      if (r.contains("paper") && r["paper"].contains(k) && r["paper"][k].is_number())
        md += " (" + Fixed(r["paper"][k].get<double>()) + ")";
    }
    for (const char* k : {"face_ratio", "head_ratio"})
      md += " | " + Fixed(r["metrics"][k]["mean"].get<double>(), 2) + " ± " +
            Fixed(r["metrics"][k]["std"].get<double>(), 2);
    md += " |\n";
  }
  md +=
      "\nacc. ratio: mean acceleration magnitude of the predicted face vertices / head rotation "
      "matrices over the ground truth's on the test clips (1 = as smooth as the data).\n";
  io::WriteFileAtomic((out_ / "table.json").string(), t.dump(2) + "\n");
  io::WriteFileAtomic((out_ / "table.md").string(), md);
  return t;
}

}  // namespace

Json RunAblation(const AblateOptions& options) {
  Ablation a(options);
  return a.Go();
}

}  // namespace ethead::train
