// srpose: one executable, one short function per subcommand.
#include <c10/util/Exception.h>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <cstring>
#include <functional>
#include <opencv2/core/utils/logger.hpp>
#include <string>
#include <vector>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/build_info.h"
#include "srpose/core/cpu_profile.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"

namespace {

struct Command {
  const char* name;
  const char* help;
  std::function<int(int, char**)> run;
};

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {"infer", "relative pose of two views (images or features npz)", srpose::cli::RunInfer},
      {"detect", "keypoints and descriptors of one image into an npz", srpose::cli::RunDetect},
      {"config", "print the resolved config", srpose::cli::RunConfig},
      {"bench", "time regressor, sgemm, train step, detectors", srpose::cli::RunBench},
      {"data", "list or check the pairs of a dataset split", srpose::cli::RunData},
      {"train", "train or fine-tune a model (one or many processes)", srpose::cli::RunTrain},
      {"eval", "evaluate SRPose and the matcher baselines on a split", srpose::cli::RunEval},
      {"compare", "several eval runs' summaries side by side", srpose::cli::RunCompare},
  };
  return commands;
}

void PrintUsage() {
  std::fprintf(stderr,
               "usage: srpose COMMAND [flags]   (srpose COMMAND --help for its flags)\n"
               "       srpose --version         (srpose, LibTorch, CUDA, GPUs, BLAS)\n");
  for (const auto& c : Commands()) std::fprintf(stderr, "  %-10s %s\n", c.name, c.help);
}

// One line on stderr per failure: the first line of the message (usage errors append the
// flag list, which --help prints on its own).
void PrintError(const std::string& message) {
  std::fprintf(stderr, "srpose: error: %s\n", message.substr(0, message.find('\n')).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  try {
    srpose::EnterProcessEnvironment(argv);
  } catch (const std::exception& e) {
    PrintError(e.what());
    return 2;
  }
  srpose::TuneAllocator();
  spdlog::set_pattern("[%H:%M:%S %^%l%$] %v");
  // OpenCV's own warnings (e.g. an image header it refuses) would add lines to stderr;
  // srpose reports those failures itself.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  if (const char* level = std::getenv("SRPOSE_LOG"))
    spdlog::set_level(spdlog::level::from_str(level));
  if (argc < 2 || !std::strcmp(argv[1], "--help") || !std::strcmp(argv[1], "-h")) {
    PrintUsage();
    return argc < 2 ? 2 : 0;
  }
  if (!std::strcmp(argv[1], "--version")) {
    const std::string info =
        srpose::FormatBuildInfo(srpose::ReadBuildInfo(), srpose::VisibleGpus(),
                                srpose::BlasLibrary(), srpose::MallocLibrary());
    std::fputs(info.c_str(), stdout);
    return 0;
  }
  for (const auto& command : Commands()) {
    if (command.name != std::string(argv[1])) continue;
    try {
      return command.run(argc, argv);
    } catch (const srpose::cli::HelpRequested& e) {
      std::printf("usage: srpose %s [flags]\n  %s\n%s", command.name, command.help, e.what());
      return 0;
    } catch (const srpose::UsageError& e) {
      PrintError(e.what());
      return 2;
    } catch (const c10::Error& e) {
      PrintError(e.what_without_backtrace());
      return 1;
    } catch (const std::bad_alloc&) {
      PrintError(std::string(argv[1]) + ": out of memory");
      return 1;
    } catch (const std::exception& e) {
      PrintError(e.what());
      return 1;
    }
  }
  PrintError(std::string("unknown command '") + argv[1] + "'");
  PrintUsage();
  return 2;
}
