// srpose config: prints the resolved config (defaults, --config chain, --set overrides).
#include <iostream>

#include "srpose/cli/common_flags.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"

namespace srpose::cli {

int RunConfig(int argc, char** argv) {
  Args args;
  args.Flag("config", "YAML config").Repeated("set", "key=value config overrides");
  args.Parse(argc, argv, 2);
  std::string yaml;
  ResolveConfig(args.Get("config"), args.All("set"), &yaml);
  std::cout << yaml;
  return 0;
}

}  // namespace srpose::cli
