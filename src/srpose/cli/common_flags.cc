#include "srpose/cli/common_flags.h"

#include "srpose/cli/args.h"
#include "srpose/core/runtime.h"
#include "srpose/jobs/jobs.h"

namespace srpose::cli {

void DeclareCommonFlags(Args* args) {
  args->Flag("config", "YAML config")
      .Repeated("set", "key=value config overrides")
      .Flag("threads", "intra-op threads (default: all cores)")
      .Flag("device", "cpu, cuda or cuda:N");
}

CommonFlags ReadCommonFlags(const Args& args) {
  CommonFlags flags;
  if (args.Has("config")) flags.user = LoadConfigFile(args.Get("config"));
  ApplyOverrides(&flags.user, args.All("set"));
  flags.config = ResolveConfig(flags.user, {}, &flags.resolved_yaml);
  flags.threads = args.GetInt("threads", 0);
  flags.device = args.Get("device");
  SetThreads(flags.threads);
  WarnIfReferenceBlas();
  return flags;
}

void DeclarePrecisionFlag(Args* args) {
  args->Flag("precision",
             "fp32, tf32 (CUDA) or bf16: the regressor, and SuperPoint (default: "
             "model.precision, detector.precision)");
}

std::optional<std::string> PrecisionFlag(const Args& args) {
  if (!args.Has("precision")) return std::nullopt;
  return args.Get("precision");
}

Precision ApplyPrecisionFlag(const Args& args, const ModelOptions& model,
                             DetectorOptions* detector) {
  return ResolvePrecision(PrecisionFlag(args), "--precision", model, detector);
}

}  // namespace srpose::cli
