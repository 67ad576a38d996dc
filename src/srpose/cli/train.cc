// srpose train: pretraining and fine-tuning runs (train/trainer.h does the work).
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>

#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/jobs/jobs.h"

namespace srpose::cli {
namespace {

// Set by SIGINT / SIGTERM; the loop saves a checkpoint at the next step boundary. A signal
// handler can only reach process-wide state, hence this one global.
std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop = true; }

// torchrun's environment (or --nproc's), then the flags, which win.
DistributedOptions DistributedFromFlags(const Args& args) {
  DistributedOptions d = DistributedFromEnvironment();
  d.world_size = args.GetInt("world-size", d.world_size);
  d.rank = args.GetInt("rank", d.rank);
  d.local_rank = args.GetInt("local-rank", d.local_rank);
  d.master_addr = args.Get("master-addr", d.master_addr);
  d.master_port = args.GetInt("master-port", d.master_port);
  d.Check();
  return d;
}

void ReportResult(const TrainResult& result, const std::string& out_dir) {
  spdlog::info("{} after {} steps; last checkpoint {}; best val AUC@20 {:.2f}%; curves {}",
               result.interrupted ? "stopped" : "finished", result.steps, result.last_checkpoint,
               100 * std::max(0.0, result.best_val_auc20), result.curves_png);
  if (result.interrupted) spdlog::info("continue with: srpose train --resume {}", out_dir);
}

}  // namespace

int RunTrain(int argc, char** argv) {
  Args args;
  args.Flag("config", "YAML config")
      .Repeated("set", "key=value config overrides")
      .Flag("init", "checkpoint to fine-tune from (overrides init:)")
      .Flag("resume", "run folder or checkpoint to continue")
      .Flag("out", "run folder (default runs/<config>-<time>, or the resumed run)")
      .Flag("threads", "intra-op threads per process (default: all cores / processes)")
      .Flag("nproc", "start N local data-parallel processes (or run under torchrun)")
      .Flag("world-size", "processes in a multi-machine run")
      .Flag("rank", "this process's rank")
      .Flag("local-rank", "this process's GPU on its machine (default: the rank)")
      .Flag("master-addr", "rendezvous host (rank 0)")
      .Flag("master-port", "rendezvous port")
      .Flag("no-progress", "no progress bar", true);
  args.Parse(argc, argv, 2);
  const int nproc = args.GetInt("nproc", 1);
  if (nproc > 1 && !args.Has("rank")) return LaunchLocalProcesses(nproc, argc, argv);

  TrainRequest request;
  request.config = args.Get("config");
  request.overrides = args.All("set");
  request.init = args.Get("init");
  request.resume = args.Get("resume");
  request.out_dir = args.Get("out");
  request.distributed = DistributedFromFlags(args);
  request.progress = !args.Has("no-progress");
  request.stop = &g_stop;
  TrainJob job = PrepareTrainJob(request);
  const int threads = args.GetInt("threads", 0);
  SetThreads(threads > 0 ? threads : DefaultThreads(job.distributed.world_size));
  WarnIfReferenceBlas();
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const bool main_rank = job.distributed.rank == 0;
  const std::string out_dir = job.out_dir;
  const TrainResult result = RunTrainJob(std::move(job));  // the job's checkpoint goes with it
  if (main_rank) ReportResult(result, out_dir);
  return 0;
}

}  // namespace srpose::cli
