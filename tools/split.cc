// ethead split: the paper's train / validation / test sets of clip folders
// (data/split_sets.h, data/protocols.h; docs/real-data.md).
#include <cstdio>
#include <string>
#include <vector>

#include "commands.h"
#include "ethead/core/config_args.h"
#include "ethead/core/error.h"
#include "ethead/data/split_sets.h"

namespace ethead::tools {

int SplitMain(int argc, char** argv) {
  std::string protocol, output;
  std::vector<std::string> data;
  ArgParser args("ethead split",
                 "split --protocol ravdess|ood --data <clips> [--data <clips> ...] --output "
                 "<folder> [--set key=value ...]",
                 "Applies the paper's protocol to clip folders and writes <output>/train, val "
                 "and test as trees of links to the clips (what `ethead train --data/--val`, "
                 "`ethead infer --input` and `ethead eval --gt` read), train.txt, val.txt, "
                 "test.txt and split.json. ravdess: 3D-RAVDESS in domain (21 actors train; of "
                 "the held-out actors statement 1 trains, statement 2 validates or tests). "
                 "ood: RAVDESS + HDTF train and validate, MEAD tests. Prints the clips per "
                 "set, actor and emotion. An existing --output is replaced only if an earlier "
                 "split made it.");
  ConfigArgs<data::OutOfDomainConfig> cfg(args, "protocol config JSON (the keys --set takes)");
  args.AddString("protocol", &protocol, "ravdess or ood", true);
  args.AddRepeated("data", &data, "clips folder (repeatable; ood: RAVDESS, HDTF and MEAD clips)");
  args.AddString("output", &output, "folder to write", true);
  args.SetEpilog(
      "examples:\n"
      "  ethead split --protocol ravdess --data clips/ravdess --output splits/ravdess\n"
      "  ethead split --protocol ood --data clips/ravdess --data clips/hdtf --data clips/mead \\\n"
      "      --output splits/ood\n"
      "  ethead split --protocol ravdess --data clips --output s --set ravdess.test_actors=[3]\n");
  if (!args.Parse(argc, argv)) return 0;
  ETHEAD_CHECK(!data.empty(), "ethead split: --data is required");
  const data::SplitProtocol p = data::ParseSplitProtocol(protocol);
  const data::SplitSummary s = data::WriteSplit(p, data, output, cfg.Resolve());
  for (const char* set : {"train", "val", "test"}) {
    const data::SetCounts& c = s.sets.at(set);
    std::printf("%-5s %6lld clips\n", set, static_cast<long long>(c.clips));
    std::string actors, emotions;
    for (const auto& [a, n] : c.by_actor) actors += " " + a + ":" + std::to_string(n);
    for (const auto& [e, n] : c.by_emotion) emotions += " " + e + ":" + std::to_string(n);
    std::printf("      actors  %s\n      emotions%s\n", actors.empty() ? " -" : actors.c_str(),
                emotions.empty() ? " -" : emotions.c_str());
  }
  std::printf("wrote '%s' (train/, val/, test/, *.txt, split.json)\n", output.c_str());
  return 0;
}

}  // namespace ethead::tools
