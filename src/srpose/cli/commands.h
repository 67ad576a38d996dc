// Subcommands of the `srpose` executable; each returns the process exit status.
#pragma once

namespace srpose::cli {

int RunInfer(int argc, char** argv);
int RunDetect(int argc, char** argv);
int RunConfig(int argc, char** argv);
int RunBench(int argc, char** argv);
int RunData(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunCompare(int argc, char** argv);

}  // namespace srpose::cli
