// srpose eval: SRPose and / or the matcher baselines over one split, with the paper's table.
#include <iostream>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/cli/common_flags.h"
#include "srpose/core/error.h"
#include "srpose/jobs/jobs.h"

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
  eval::EvalJob job = PrepareEvalJob(flags.config, flags.user, args.Get("checkpoint"), flags.device,
                                     PrecisionFlag(args));
  job.options = EvalFromFlags(args, job.options);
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
