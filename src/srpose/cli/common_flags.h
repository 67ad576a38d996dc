// The flags every job-running subcommand shares, over the config (srpose/jobs/app_config.h).
#pragma once

#include <optional>
#include <string>

#include "srpose/core/config.h"
#include "srpose/core/precision.h"
#include "srpose/jobs/app_config.h"

namespace srpose::cli {

class Args;

// --config, --set, --threads and --device.
void DeclareCommonFlags(Args* args);

struct CommonFlags {
  AppConfig config;           // resolved: defaults, then the config files, then --set
  std::string resolved_yaml;  // `config` as YAML
  ConfigSource user;          // what the user set (files and --set), without defaults
  int threads = 0;            // --threads; 0 = all cores
  std::string device;         // --device; empty when not given
};

// Reads the shared flags, resolves and validates the config and sets the thread count.
CommonFlags ReadCommonFlags(const Args& args);

// --precision of infer and eval: fp32, tf32 or bf16.
void DeclarePrecisionFlag(Args* args);
// --precision's value; none when the flag is not given.
std::optional<std::string> PrecisionFlag(const Args& args);
// ResolvePrecision (srpose/jobs/jobs.h) of --precision.
Precision ApplyPrecisionFlag(const Args& args, const ModelOptions& model,
                             DetectorOptions* detector);

}  // namespace srpose::cli
