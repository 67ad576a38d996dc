#include "srpose/cli/app_config.h"

#include <spdlog/spdlog.h>

namespace srpose::cli {

AppConfig ResolveConfig(const std::string& config_path, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml) {
  ConfigSource source = config_path.empty() ? ConfigSource{} : LoadConfigFile(config_path);
  ApplyOverrides(&source, overrides);
  AppConfig config = ReadConfig<AppConfig>(source);
  const std::string yaml = WriteConfig(config);
  spdlog::debug("resolved config:\n{}", yaml);
  if (resolved_yaml) *resolved_yaml = yaml;
  return config;
}

}  // namespace srpose::cli
