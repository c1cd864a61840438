#include "ethead/train/export_encoder.h"

#include <filesystem>
#include <set>

#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/io/checkpoint.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/mase/self_distillation.h"
#include "ethead/mase/speech_encoder.h"
#include "ethead/train/pretrain.h"

namespace ethead::train {
namespace fs = std::filesystem;

namespace {

constexpr const char* kExportFormat = "ethead-mase-encoder";

std::string FindCheckpoint(const std::string& run, const std::string& checkpoint) {
  ETHEAD_CHECK(fs::is_directory(run), "--run '", run, "' is not a folder");
  if (checkpoint.empty()) return io::ResolveCheckpoint(run);
  std::string name = checkpoint;
  if (name.find_first_not_of("0123456789") == std::string::npos)
    name = io::CheckpointDirName(std::stoll(name));
  for (const auto& [step, dir] : io::ListCheckpoints(run))
    if (fs::path(dir).filename() == name) return dir;
  std::string have;
  for (const auto& [step, dir] : io::ListCheckpoints(run))
    have += (have.empty() ? "" : ", ") + fs::path(dir).filename().string();
  ETHEAD_FAIL("run '", run, "' has no checkpoint '", checkpoint, "' (has: ", have, ")");
}

// An output folder this command may write: absent, empty, or an earlier export.
void CheckOutput(const std::string& output) {
  if (!fs::exists(output)) return;
  ETHEAD_CHECK(fs::is_directory(output), "--output '", output,
               "' exists and is not a folder: refusing to replace it");
  if (fs::is_empty(output)) return;
  const fs::path marker = fs::path(output) / "export.json";
  bool ours = false;
  if (fs::exists(marker)) {
    try {
      ours = Json::parse(io::ReadFile(marker.string())).value("format", "") == kExportFormat;
    } catch (const std::exception&) {
    }
  }
  // io::AtomicDirectory marks every folder it commits (io/output_policy.h).
  const std::set<std::string> known = {"model.safetensors", "config.json", "export.json",
                                       io::kOutputMarker};
  for (const auto& e : fs::directory_iterator(output))
    ours = ours && known.count(e.path().filename().string());
  ETHEAD_CHECK(ours, "--output '", output,
               "' holds files that `ethead export-encoder` did not write: refusing to replace "
               "them; choose a new folder");
}

}  // namespace

ExportedEncoder ExportSpeechEncoder(const std::string& run, const std::string& checkpoint,
                                    const std::string& output) {
  ETHEAD_CHECK(!output.empty(), "export-encoder: no --output folder");
  ExportedEncoder r;
  r.checkpoint = FindCheckpoint(run, checkpoint);
  CheckOutput(output);
  const io::Checkpoint ck = io::LoadCheckpoint(r.checkpoint, /*with_optimizer=*/false);
  const std::string config_file = r.checkpoint + "/config.json";
  const PretrainConfig config = WithContext("checkpoint '" + config_file + "'",
                                            [&] { return FromJson<PretrainConfig>(ck.config); });
  ETHEAD_CHECK(ck.state.contains("step"), "checkpoint '", r.checkpoint, "': state.json lacks step");
  r.step = ck.state["step"].get<int64_t>();
  mase::SelfDistillation model(config.model);
  model->LoadState(ck.model, r.checkpoint + "/model.safetensors");
  const mase::SpeechEncoder encoder = mase::ExtractSpeechEncoder(model);
  r.dim = encoder.dim();
  io::AtomicDirectory dir(output);
  encoder.Save(dir.temp_path());
  const Json provenance = {{"format", kExportFormat},
                           {"run", fs::absolute(run).string()},
                           {"checkpoint", fs::absolute(r.checkpoint).string()},
                           {"step", r.step},
                           {"dim", r.dim}};
  io::WriteFileAtomic(dir.Path("export.json"), provenance.dump(2) + "\n");
  dir.Commit();
  return r;
}

}  // namespace ethead::train
