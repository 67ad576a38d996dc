#include "srpose/jobs/app_config.h"

#include <spdlog/spdlog.h>

namespace srpose {

AppConfig ResolveConfig(ConfigSource source, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml) {
  ApplyOverrides(&source, overrides);
  AppConfig config = ReadConfig<AppConfig>(source);
  const std::string yaml = WriteConfig(config);
  spdlog::debug("resolved config:\n{}", yaml);
  if (resolved_yaml) *resolved_yaml = yaml;
  return config;
}

AppConfig ResolveConfig(const std::string& config_path, const std::vector<std::string>& overrides,
                        std::string* resolved_yaml) {
  return ResolveConfig(config_path.empty() ? ConfigSource{} : LoadConfigFile(config_path),
                       overrides, resolved_yaml);
}

AppConfig ResolveConfigText(const std::string& text, const std::string& name,
                            const std::vector<std::string>& overrides, std::string* resolved_yaml) {
  return ResolveConfig(LoadConfigText(text, name), overrides, resolved_yaml);
}

}  // namespace srpose
