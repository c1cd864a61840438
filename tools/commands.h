// The subcommands of the `ethead` CLI. Each lives in tools/<name>.cc, parses its
// options, calls a library facade and reports; no algorithm lives here.
#ifndef ETHEAD_TOOLS_COMMANDS_H_
#define ETHEAD_TOOLS_COMMANDS_H_

namespace ethead::tools {

// Each takes the arguments after the subcommand name and returns the exit code.
int InfoMain(int argc, char** argv);
int FeaturesMain(int argc, char** argv);
int EmbedMain(int argc, char** argv);
int FlameSynthMain(int argc, char** argv);
int ExportMain(int argc, char** argv);
int EvalMain(int argc, char** argv);
int PrepMain(int argc, char** argv);
int TrainMain(int argc, char** argv);
int PretrainMain(int argc, char** argv);
int TrainLatentMain(int argc, char** argv);
int ExportEncoderMain(int argc, char** argv);
int ExportEncoderMain(int argc, char** argv);
int InferMain(int argc, char** argv);
int StreamMain(int argc, char** argv);
int BenchMain(int argc, char** argv);
int SynthMain(int argc, char** argv);
int MasksMain(int argc, char** argv);
int ImportMain(int argc, char** argv);
int SplitMain(int argc, char** argv);
int AblateMain(int argc, char** argv);
int ViewMain(int argc, char** argv);
#ifdef ETHEAD_WITH_RENDER
int RenderMain(int argc, char** argv);
#endif

}  // namespace ethead::tools

#endif  // ETHEAD_TOOLS_COMMANDS_H_
