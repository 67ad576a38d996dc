// srpose bench: timings of the regressor forward, a reference sgemm, the training step and
// the detectors / whole-pair pipelines (docs/PERFORMANCE.md), each kind a part of the bench
// library (srpose/bench/kinds.h). One JSON object with --json, a readable table otherwise.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "srpose/bench/kinds.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/common_flags.h"
#include "srpose/core/registry.h"

namespace srpose::cli {
namespace {

void DeclareBenchFlags(Args* args) {
  args->Flag("what", "what to time: " + bench::KindNames())
      .Flag("keypoints", "keypoints per view / image (default 2048; train-step 1024)")
      .Flag("layers", "model layers (default 6, or the config's model.n_layers)")
      .Flag("batch",
            "pairs per forward (regressor: 1, train-step: 32), images per detector call "
            "(1), pairs per loader batch (trainer.batch_size)")
      .Flag("runs", "timed runs (default 5; train-step 3)")
      .Flag("warmup", "untimed runs before them (default 1)")
      .Flag("precision",
            "fp32, tf32 or bf16 for the regressor, train-step and the pair's regressor "
            "(default fp32; train-step: the config's trainer.precision); detectors and the "
            "pair's detector: fp32 or bf16 (default: detector.precision)")
      .Flag("json", "print one JSON object on stdout", true);
  for (const bench::KindFlag& flag : bench::KindFlags()) {
    args->Flag(flag.name, NameList(bench::KindsReading(flag.name), ", ") + ": " + flag.help);
  }
  DeclareCommonFlags(args);
}

std::optional<int> IntFlag(const Args& args, const std::string& name) {
  if (!args.Has(name)) return std::nullopt;
  return args.GetInt(name, 0);
}

bench::BenchRequest ReadRequest(const Args& args, const CommonFlags& flags) {
  bench::BenchRequest q;
  q.what = args.Require("what");
  q.keypoints = IntFlag(args, "keypoints"), q.layers = IntFlag(args, "layers");
  q.batch = IntFlag(args, "batch");
  q.runs = IntFlag(args, "runs"), q.warmup = IntFlag(args, "warmup");
  if (args.Has("precision")) q.precision = args.Get("precision");
  if (!flags.device.empty()) q.device = flags.device;
  for (const bench::KindFlag& f : bench::KindFlags()) {
    if (args.Has(f.name)) q.kind_flags[f.name] = args.Get(f.name);
  }
  q.model = flags.config.model, q.detector = flags.config.detector;
  q.data = flags.config.data, q.trainer = flags.config.trainer;
  return q;
}

void PrintTable(const nlohmann::json& r) {
  std::printf("%-16s %s\n", "field", "value");
  for (const auto& [key, value] : r.items()) {
    if (key == "runs_ms") continue;
    if (value.is_number_float()) {
      std::printf("%-16s %.3f\n", key.c_str(), value.get<double>());
    } else if (value.is_string()) {
      std::printf("%-16s %s\n", key.c_str(), value.get<std::string>().c_str());
    } else {
      std::printf("%-16s %s\n", key.c_str(), value.dump().c_str());
    }
  }
}

}  // namespace

int RunBench(int argc, char** argv) {
  Args args;
  DeclareBenchFlags(&args);
  args.Parse(argc, argv, 2);
  const CommonFlags flags = ReadCommonFlags(args);
  const nlohmann::json j = bench::RunBench(ReadRequest(args, flags));
  if (args.Has("json")) {
    std::cout << j.dump() << std::endl;
  } else {
    PrintTable(j);
  }
  return 0;
}

}  // namespace srpose::cli
