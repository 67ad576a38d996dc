// srpose eval: SRPose and / or the matcher baselines over one split, with the paper's table.
#include <iostream>

#include "eval/pipeline.h"
#include "srpose/cli/app_config.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"

namespace srpose::cli {
namespace {

// Flags override the config's `eval` section; a bad value is a usage error.
EvalOptions EvalFromFlags(const Args& args, EvalOptions o) {
  if (args.Has("method")) o.methods = args.Get("method");
  if (args.Has("split")) o.split = args.Get("split");
  if (args.Has("error-path")) o.error_path = args.Get("error-path");
  o.limit = args.GetInt("limit", o.limit);
  o.qualitative = args.GetInt("qualitative", o.qualitative);
  o.warmup = args.GetInt("warmup", o.warmup);
  try {
    o.Check();
  } catch (const ConfigError& e) {
    throw UsageError("eval." + std::string(e.what()));
  }
  return o;
}

}  // namespace

int RunEval(int argc, char** argv) {
  Args args;
  args.Flag("checkpoint", "srpose checkpoint (method srpose; SuperPoint weights for baselines)")
      .Flag("method", "comma-separated: srpose, sift-ransac, superpoint-mnn-ransac")
      .Flag("split", "train, val or test (default test)")
      .Flag("limit", "first N pairs only")
      .Flag("out", "output folder (default runs/eval)")
      .Flag("error-path",
            "a (float32, clip 0.99999) or b (float64); default a for srpose, b for baselines")
      .Flag("submission", "write the map-free submission zip here")
      .Flag("qualitative", "qualitative pictures of the first K pairs")
      .Flag("warmup", "untimed passes over the first pair (default 1)")
      .Flag("no-progress", "no progress bar", true);
  DeclareCommonFlags(&args);
  DeclarePrecisionFlag(&args);
  args.Parse(argc, argv, 2);
  const CommonFlags flags = ReadCommonFlags(args);
  const AppConfig& config = flags.config;
  eval::EvalJob job;
  job.user_config = flags.user;
  job.data = config.data;
  job.detector = config.detector;
  job.options = EvalFromFlags(args, config.eval);
  job.checkpoint = args.Get("checkpoint");
  job.device = flags.device.empty() ? "cpu" : flags.device;
  job.detector.device = job.device;
  DetectorOptions served;  // --precision's detector half: SRPose's detector (HasBf16)
  job.precision = ApplyPrecisionFlag(args, config.model, &served);
  if (args.Has("precision")) job.detector_precision = served.precision;
  job.out_dir = args.Get("out", "runs/eval");
  job.submission = args.Get("submission");
  job.threads = flags.threads;
  job.progress = !args.Has("no-progress");
  const eval::EvalReport report = eval::RunEvalJob(job);
  std::cout << report.markdown << "\nWrote " << job.out_dir
            << "/{results.jsonl, summary.json, summary.md}";
  for (const auto& p : report.pictures) std::cout << ", " << p;
  std::cout << std::endl;
  return 0;
}

}  // namespace srpose::cli
