#include "srpose/cli/app_config.h"

#include <spdlog/spdlog.h>

#include "srpose/cli/args.h"
#include "srpose/core/runtime.h"

namespace srpose::cli {

namespace {
AppConfig Resolve(ConfigSource source, const std::vector<std::string>& overrides,
                  std::string* resolved_yaml) {
  ApplyOverrides(&source, overrides);
  AppConfig config = ReadConfig<AppConfig>(source);
  const std::string yaml = WriteConfig(config);
  spdlog::debug("resolved config:\n{}", yaml);
  if (resolved_yaml) *resolved_yaml = yaml;
  return config;
}
}  // namespace

AppConfig ResolveConfig(const std::string& config_path, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml) {
  return Resolve(config_path.empty() ? ConfigSource{} : LoadConfigFile(config_path), overrides,
                 resolved_yaml);
}

AppConfig ResolveConfigText(const std::string& text, const std::string& name,
                            const std::vector<std::string>& overrides, std::string* resolved_yaml) {
  return Resolve(LoadConfigText(text, name), overrides, resolved_yaml);
}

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
  flags.config = Resolve(flags.user, {}, &flags.resolved_yaml);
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

Precision ApplyPrecisionFlag(const Args& args, const ModelOptions& model,
                             DetectorOptions* detector) {
  if (!args.Has("precision")) return ParsePrecision(model.precision, "model.precision");
  const Precision precision = ParsePrecision(args.Get("precision"), "--precision");
  if (HasBf16(detector->name))
    detector->precision = precision == Precision::kBf16 ? "bf16" : "fp32";
  return precision;
}

}  // namespace srpose::cli
