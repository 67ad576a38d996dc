// srpose train: pretraining and fine-tuning runs (train/trainer.h does the work).
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <thread>

#include "srpose/cli/app_config.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "train/job.h"

namespace srpose::cli {
namespace {

namespace fs = std::filesystem;

// Set by SIGINT / SIGTERM; the loop saves a checkpoint at the next step boundary. A signal
// handler can only reach process-wide state, hence this one global.
std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop = true; }

// runs/<config stem>, so a fine-tuning config can name its parent's run (init:).
std::string DefaultRunDir(const std::string& config_path) {
  return "runs/" +
         (config_path.empty() ? std::string("run") : fs::path(config_path).stem().string());
}

// --resume takes a run folder (its last.ckpt) or a checkpoint file.
std::string ResumeCheckpoint(const std::string& resume) {
  if (fs::is_directory(resume)) return (fs::path(resume) / "last.ckpt").string();
  return resume;
}

AppConfig LoadRunConfig(const Args& args, const std::string& resume_ckpt, std::string* yaml) {
  if (!resume_ckpt.empty() && !args.Has("config")) {
    const Checkpoint ck = LoadCheckpoint(resume_ckpt);
    SRPOSE_CHECK(!ck.config.empty(), resume_ckpt, ": has no saved config; pass --config");
    return ResolveConfigText(ck.config, resume_ckpt + " (saved config)", args.All("set"), yaml);
  }
  return ResolveConfig(args.Get("config"), args.All("set"), yaml);
}

DistributedOptions DistributedFromFlags(const Args& args) {
  DistributedOptions d;
  d.world_size = args.GetInt("world-size", 1);
  d.rank = args.GetInt("rank", 0);
  d.master_addr = args.Get("master-addr", "127.0.0.1");
  d.master_port = args.GetInt("master-port", 29500);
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
      .Flag("nproc", "start N local data-parallel processes")
      .Flag("world-size", "processes in a multi-machine run")
      .Flag("rank", "this process's rank")
      .Flag("master-addr", "rendezvous host (rank 0)")
      .Flag("master-port", "rendezvous port")
      .Flag("no-progress", "no progress bar", true);
  args.Parse(argc, argv, 2);
  const int nproc = args.GetInt("nproc", 1);
  if (nproc > 1 && !args.Has("rank")) return LaunchLocalProcesses(nproc, argc, argv);

  TrainJob job;
  job.distributed = DistributedFromFlags(args);
  job.resume = args.Has("resume") ? ResumeCheckpoint(args.Get("resume")) : "";
  AppConfig config = LoadRunConfig(args, job.resume, &job.config_yaml);
  SetThreads(args.GetInt("threads", 0) > 0
                 ? args.GetInt("threads", 0)
                 : std::max(1, static_cast<int>(std::thread::hardware_concurrency()) /
                                   job.distributed.world_size));
  WarnIfReferenceBlas();
  job.model = config.model;
  job.detector = config.detector;
  job.data = config.data;
  job.trainer = config.trainer;
  job.loss = config.loss;
  job.init = args.Get("init", config.init);
  job.cache_dir = config.cache_dir;
  job.out_dir = args.Get("out", job.resume.empty() ? DefaultRunDir(args.Get("config"))
                                                   : fs::path(job.resume).parent_path().string());
  job.stop = &g_stop;
  job.progress = !args.Has("no-progress");
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  const TrainResult result = RunTrainJob(job);
  if (job.distributed.rank == 0) ReportResult(result, job.out_dir);
  return 0;
}

}  // namespace srpose::cli
