// srpose compare RUN_DIR...: several runs' summary.json side by side in one table.
#include <iostream>
#include <nlohmann/json.hpp>

#include "eval/results.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"

namespace srpose::cli {

int RunCompare(int argc, char** argv) {
  Args args;
  args.Parse(argc, argv, 2);
  if (args.positional().empty()) {
    throw UsageError("usage: srpose compare RUN_DIR... (folders holding summary.json)");
  }
  std::vector<std::string> names;
  std::vector<nlohmann::json> summaries;
  for (const auto& dir : args.positional()) {
    const std::string path = dir + "/summary.json";
    try {
      summaries.push_back(nlohmann::json::parse(ReadFile(path)));
    } catch (const nlohmann::json::exception& e) {
      SRPOSE_FAIL(path, ": not JSON (", e.what(), ")");
    }
    SRPOSE_CHECK(summaries.back().contains("rows") && summaries.back().contains("columns"), path,
                 ": not an srpose summary (no rows / columns)");
    names.push_back(dir);
  }
  std::cout << eval::CompareTable(names, summaries);
  return 0;
}

}  // namespace srpose::cli
