// The paper's probe of MASE (docs/mase-training.md, "The probe"): a two-layer
// MLP on an encoder's frozen pooled features, trained on the clips of every
// speaker but one and tested on the held-out speaker, predicting the clip's
// emotion (8 classes) and its visual motion energy. Compares encoders: MASE
// exports (one per seed) and randomly initialised encoders of a config.
//
//   mase_probe --data <clips: Actor_AA/<RAVDESS name>.wav + .npz> --flame <model.npz>
//              --heldout <actor> --encoder <name>=<export>[,<export>...]
//              [--random <name>=<mase config.json>] [--seeds 0,1,2] [--hidden 256]
//              [--epochs 300] [--lr 1e-3] [--output probe.json]
//
// Clips are read as `ethead synth` writes them; the emotion is the RAVDESS
// name's field (1..8), the speaker its actor field. Visual motion energy: the
// mean speed of the FLAME vertices (metres a second) of the clip's motion,
// the quantity the rendered video shows; the probe predicts its logarithm,
// standardised with the training clips' statistics, and is scored by R² on
// the held-out clips. Features are standardised the same way. Seed s trains
// the MLP from seed s on the s-th export of an encoder (the last export when
// fewer are given), or on a random encoder drawn with seed s. Full-batch
// Adam, cross-entropy + mean squared error.
//
// Prints a Markdown table and writes the JSON (per encoder: per-seed and
// mean ± std emotion accuracy and energy R²; the chance accuracy; the clips).
#include <ATen/ATen.h>
#include <torch/nn/modules/linear.h>
#include <torch/optim/adam.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "ethead/audio/decode.h"
#include "ethead/core/args.h"
#include "ethead/core/config.h"
#include "ethead/core/error.h"
#include "ethead/core/progress.h"
#include "ethead/data/protocols.h"
#include "ethead/flame/flame_model.h"
#include "ethead/flame/sequence.h"
#include "ethead/io/file_util.h"
#include "ethead/io/output_policy.h"
#include "ethead/mase/config.h"
#include "ethead/mase/speech_encoder.h"

using namespace ethead;

namespace {

struct Clip {
  std::string name;
  int actor = 0, emotion = 0;  // emotion 1..8
  std::vector<float> samples;
  double energy = 0;  // mean vertex speed, m/s
};

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t b = 0;  // empty fields are skipped
  while (b <= s.size()) {
    const size_t e = std::min(s.find(sep, b), s.size());
    if (e > b) out.push_back(s.substr(b, e - b));
    b = e + 1;
  }
  return out;
}

std::vector<Clip> LoadClips(const std::string& root, const flame::FlameModel& model) {
  std::vector<Clip> clips;
  const auto wavs = io::ListFiles(root, {".wav"});
  Progress progress("probe: clips", static_cast<int64_t>(wavs.size()), "clips");
  for (const std::string& wav : wavs) {
    const std::string npz = wav.substr(0, wav.size() - 4) + ".npz";
    ETHEAD_CHECK(std::filesystem::is_regular_file(npz), "clip '", wav, "' has no motion file '",
                 npz, "'");
    const data::RavdessName n = data::ParseRavdessName(wav);
    Clip c;
    c.name = n.stem;
    c.actor = n.actor;
    c.emotion = n.emotion;
    ETHEAD_CHECK(c.emotion >= 1 && c.emotion <= 8, "'", wav, "': emotion code ", c.emotion,
                 " outside 1..8");
    c.samples = audio::LoadAudio(wav);
    const flame::FlameSequence seq = flame::ReadFlameSequence(npz);
    ETHEAD_CHECK(seq.frames() >= 2, "'", npz, "': fewer than 2 frames");
    at::NoGradGuard no_grad;
    const at::Tensor v = flame::SequenceVertices(model, seq, /*zero_pose=*/false);  // (T, V, 3)
    const at::Tensor speed = (v.slice(0, 1) - v.slice(0, 0, -1)).norm(2, -1).mean() * seq.fps;
    c.energy = speed.item<double>();
    clips.push_back(std::move(c));
    progress.Advance();
  }
  ETHEAD_CHECK(!clips.empty(), "no clip (<name>.wav + <name>.npz) under '", root, "'");
  return clips;
}

struct Scores {
  double accuracy = 0, r2 = 0;
};

// Trains the probe on rows `train` of (features, labels, energy) and scores it on `test`.
Scores Probe(const at::Tensor& features, const at::Tensor& labels, const at::Tensor& energy,
             const at::Tensor& train, const at::Tensor& test, int64_t hidden, int64_t epochs,
             double lr, uint64_t seed) {
  at::manual_seed(seed);
  const at::Tensor xtr = features.index_select(0, train), xte = features.index_select(0, test);
  const at::Tensor mean = xtr.mean(0), std = xtr.std(0).clamp_min(1e-6);
  const at::Tensor a = (xtr - mean) / std, b = (xte - mean) / std;
  const at::Tensor ytr = labels.index_select(0, train), yte = labels.index_select(0, test);
  const at::Tensor etr = energy.index_select(0, train), ete = energy.index_select(0, test);
  const at::Tensor emean = etr.mean(), estd = etr.std().clamp_min(1e-9);
  const at::Tensor ztr = (etr - emean) / estd, zte = (ete - emean) / estd;

  torch::nn::Linear l1(features.size(1), hidden), l2(hidden, 9);
  std::vector<at::Tensor> params = l1->parameters();
  for (const auto& p : l2->parameters()) params.push_back(p);
  torch::optim::Adam opt(params, torch::optim::AdamOptions(lr).weight_decay(1e-4));
  auto forward = [&](const at::Tensor& x) { return l2->forward(at::relu(l1->forward(x))); };
  for (int64_t e = 0; e < epochs; ++e) {
    const at::Tensor out = forward(a);
    const at::Tensor loss =
        at::cross_entropy_loss(out.slice(1, 0, 8), ytr) + at::mse_loss(out.select(1, 8), ztr);
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
  at::NoGradGuard no_grad;
  const at::Tensor out = forward(b);
  Scores s;
  s.accuracy = out.slice(1, 0, 8).argmax(1).eq(yte).to(at::kDouble).mean().item<double>();
  const at::Tensor pred = out.select(1, 8);
  const double ss_res = (pred - zte).pow(2).sum().item<double>();
  const double ss_tot = (zte - zte.mean()).pow(2).sum().item<double>();
  s.r2 = 1.0 - ss_res / std::max(ss_tot, 1e-12);
  return s;
}

Json MeanStd(const std::vector<double>& v) {
  double m = 0, q = 0;
  for (double x : v) m += x;
  m /= v.size();
  for (double x : v) q += (x - m) * (x - m);
  const double sd = v.size() > 1 ? std::sqrt(q / (v.size() - 1)) : 0.0;
  return {{"mean", m}, {"std", sd}, {"values", v}};
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string data, flame_path, seeds_text = "0,1,2", output;
    std::vector<std::string> encoders, randoms;
    int64_t heldout = 0, hidden = 256, epochs = 300;
    double lr = 1e-3;
    ArgParser args("mase_probe", "--data <clips> --flame <model.npz> --heldout <actor> [options]",
                   "MASE's probe: a 2-layer MLP on frozen pooled features, held-out speaker");
    args.AddString("data", &data, "clips: <name>.wav + <name>.npz with RAVDESS names", true);
    args.AddString("flame", &flame_path, "the FLAME model the motion is meant for", true);
    args.AddInt("heldout", &heldout, "the test speaker (RAVDESS actor number)");
    args.AddRepeated("encoder", &encoders, "name=<export>[,<export>...]: one export per seed");
    args.AddRepeated("random", &randoms, "name=<mase config>: randomly initialised encoders");
    args.AddString("seeds", &seeds_text, "comma-separated seeds (default 0,1,2)");
    args.AddInt("hidden", &hidden, "the MLP's hidden width (default 256)");
    args.AddInt("epochs", &epochs, "full-batch Adam steps (default 300)");
    args.AddDouble("lr", &lr, "Adam's learning rate (default 1e-3)");
    args.AddString("output", &output, "the JSON report");
    if (!args.Parse(argc - 1, argv + 1)) return 0;
    ETHEAD_CHECK(heldout > 0, "--heldout: an actor number >= 1, got ", heldout);
    ETHEAD_CHECK(!encoders.empty() || !randoms.empty(), "--encoder or --random: nothing to probe");
    ETHEAD_CHECK(hidden >= 1 && epochs >= 1 && lr > 0, "--hidden, --epochs, --lr must be positive");
    std::vector<uint64_t> seeds;
    for (const std::string& s : Split(seeds_text, ',')) seeds.push_back(std::stoull(s));
    ETHEAD_CHECK(!seeds.empty(), "--seeds: no seed");
    if (!output.empty()) io::CheckOutputFile(output);

    std::vector<std::pair<std::string, std::vector<std::string>>> exports;
    for (const std::string& e : encoders) {
      const size_t eq = e.find('=');
      ETHEAD_CHECK(eq != std::string::npos && eq > 0, "--encoder '", e, "': expected name=dir");
      exports.push_back({e.substr(0, eq), Split(e.substr(eq + 1), ',')});
    }
    std::vector<std::pair<std::string, mase::MaseConfig>> random_configs;
    for (const std::string& r : randoms) {
      const size_t eq = r.find('=');
      ETHEAD_CHECK(eq != std::string::npos && eq > 0, "--random '", r, "': expected name=config");
      random_configs.push_back({r.substr(0, eq), mase::LoadMaseModelConfig(r.substr(eq + 1))});
    }

    const flame::FlameModel model = flame::FlameModel::Load(flame_path);
    const std::vector<Clip> clips = LoadClips(data, model);
    std::vector<int64_t> train_rows, test_rows, labels;
    std::vector<double> energy;
    for (size_t i = 0; i < clips.size(); ++i) {
      (clips[i].actor == heldout ? test_rows : train_rows).push_back(static_cast<int64_t>(i));
      labels.push_back(clips[i].emotion - 1);
      energy.push_back(std::log(std::max(clips[i].energy, 1e-9)));
    }
    ETHEAD_CHECK(!test_rows.empty(), "--heldout ", heldout, ": no clip of that actor under '", data,
                 "'");
    ETHEAD_CHECK(!train_rows.empty(), "every clip under '", data, "' is of the held-out actor");
    const at::Tensor train = at::tensor(train_rows), test = at::tensor(test_rows);
    const at::Tensor y = at::tensor(labels), en = at::tensor(energy, at::kFloat);

    auto pooled = [&](const mase::SpeechEncoder& enc) {
      std::vector<at::Tensor> rows;
      for (const Clip& c : clips) rows.push_back(enc.Pooled(c.samples));
      return at::stack(rows).to(at::kFloat);
    };
    Json report = {{"data", data},
                   {"heldout_actor", heldout},
                   {"train_clips", train_rows.size()},
                   {"test_clips", test_rows.size()},
                   {"chance_accuracy", 1.0 / 8},
                   {"hidden", hidden},
                   {"epochs", epochs},
                   {"lr", lr},
                   {"seeds", seeds},
                   {"encoders", Json::object()}};
    auto run = [&](const std::string& name, auto&& encoder_of_seed) {
      std::vector<double> acc, r2;
      for (size_t k = 0; k < seeds.size(); ++k) {
        const at::Tensor x = pooled(encoder_of_seed(k));
        const Scores s = Probe(x, y, en, train, test, hidden, epochs, lr, seeds[k]);
        acc.push_back(s.accuracy);
        r2.push_back(s.r2);
        std::fprintf(stderr, "probe %s seed %llu: emotion accuracy %.3f, energy R2 %.3f\n",
                     name.c_str(), static_cast<unsigned long long>(seeds[k]), s.accuracy, s.r2);
      }
      report["encoders"][name] = {{"emotion_accuracy", MeanStd(acc)}, {"energy_r2", MeanStd(r2)}};
    };
    for (const auto& [name, dirs] : exports)
      run(name, [&, &dirs = dirs](size_t k) {
        return mase::SpeechEncoder::Load(dirs[std::min(k, dirs.size() - 1)]);
      });
    for (const auto& [name, config] : random_configs)
      run(name, [&, &config = config](size_t k) {
        at::manual_seed(1000 + seeds[k]);
        return mase::SpeechEncoder(config);
      });

    std::printf("| encoder | emotion accuracy (chance 0.125) | motion energy R² |\n");
    std::printf("| --- | --- | --- |\n");
    for (auto it = report["encoders"].begin(); it != report["encoders"].end(); ++it) {
      const Json& a = (*it)["emotion_accuracy"];
      const Json& r = (*it)["energy_r2"];
      std::printf("| %s | %.3f ± %.3f | %.3f ± %.3f |\n", it.key().c_str(), a["mean"].get<double>(),
                  a["std"].get<double>(), r["mean"].get<double>(), r["std"].get<double>());
    }
    if (!output.empty()) io::WriteFileAtomic(output, report.dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "mase_probe: error: %s\n", e.what());
    return 1;
  }
}
