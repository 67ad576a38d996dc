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
#include "srpose/features/detector.h"
#include "train/trainer.h"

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

  DistributedOptions dist_options;
  dist_options.world_size = args.GetInt("world-size", 1);
  dist_options.rank = args.GetInt("rank", 0);
  dist_options.master_addr = args.Get("master-addr", "127.0.0.1");
  dist_options.master_port = args.GetInt("master-port", 29500);
  dist_options.Check();

  const std::string resume = args.Has("resume") ? ResumeCheckpoint(args.Get("resume")) : "";
  std::string yaml;
  AppConfig config = LoadRunConfig(args, resume, &yaml);
  if (args.Has("init")) config.init = args.Get("init");
  SetThreads(args.GetInt("threads", 0) > 0
                 ? args.GetInt("threads", 0)
                 : std::max(1, static_cast<int>(std::thread::hardware_concurrency()) /
                                   dist_options.world_size));
  WarnIfReferenceBlas();
  const torch::Device device = ParseDevice(config.trainer.device);

  std::unique_ptr<Detector> detector;
  std::unique_ptr<TrainableSuperPoint> trainable;
  TensorMap extractor;
  if (config.data.name != "synthetic_keypoints") {
    if (config.detector.HasWeights()) {
      SRPOSE_CHECK(!config.detector.weights.empty(), "detector.weights: ", config.detector.name,
                   " needs a checkpoint with extractor weights (scripts/convert_",
                   config.detector.name, ".py; SuperPoint: also convert_official_checkpoint.py)");
      extractor = LoadExtractorWeights(config.detector.weights);
    }
    if (config.detector.trainable != "none") {
      trainable = std::make_unique<TrainableSuperPoint>(config.detector, extractor);
      spdlog::info(
          "detector.trainable={}: the feature cache is bypassed; images go through "
          "SuperPoint in every training step",
          config.detector.trainable);
    } else {
      detector = MakeDetector(config.detector, extractor);
    }
  }
  const auto source = [&](const std::string& split) {
    return trainable ? MakeEndToEndSource(config.data, split, *trainable)
                     : MakeFeatureSource(config.data, split, detector.get(), config.cache_dir);
  };
  const auto train = source("train");
  std::unique_ptr<FeatureSource> val;
  try {
    val = source("val");
  } catch (const Error& e) {
    spdlog::warn("no validation split ({}); training without validation", e.what());
  }
  if (const auto* detected = dynamic_cast<const DetectedFeatureSource*>(train.get())) {
    detected->Warm(config.trainer.workers, "features (train)");
  }
  if (const auto* detected = dynamic_cast<const DetectedFeatureSource*>(val.get())) {
    detected->Warm(config.trainer.workers, "features (val)",
                   static_cast<size_t>(config.trainer.val_pairs));
  }
  if (config.model.descriptor_dim == 0) config.model.descriptor_dim = train->descriptor_dim();
  SRPOSE_CHECK(config.model.descriptor_dim == train->descriptor_dim(), "model.descriptor_dim ",
               config.model.descriptor_dim, " does not match the detector's ",
               train->descriptor_dim());

  Distributed distributed(dist_options, device);
  TrainSetup setup;
  setup.trainer = config.trainer;
  setup.model = config.model;
  setup.loss = config.loss;
  setup.train = train.get();
  setup.val = val.get();
  setup.out_dir = args.Get("out", resume.empty() ? DefaultRunDir(args.Get("config"))
                                                 : fs::path(resume).parent_path().string());
  SRPOSE_CHECK(!resume.empty() || !fs::exists(fs::path(setup.out_dir) / "last.ckpt"), setup.out_dir,
               ": already holds a run (last.ckpt); continue it with --resume ", setup.out_dir,
               " or choose another --out");
  setup.config_yaml = yaml;
  setup.features =
      config.data.name == "synthetic_keypoints" ? kKeypointLevelFeatures : config.detector.name;
  setup.num_keypoints = config.detector.max_keypoints;
  setup.extractor = extractor;
  setup.detector = trainable.get();
  setup.init = config.init;
  setup.resume = resume;
  setup.distributed = dist_options.world_size > 1 ? &distributed : nullptr;
  setup.stop = &g_stop;
  setup.progress = !args.Has("no-progress") && distributed.is_main();
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  if (distributed.is_main())
    spdlog::info("run folder {}; resolved config:\n{}", setup.out_dir, yaml);

  const TrainResult result = Train(setup);
  if (distributed.is_main()) {
    spdlog::info("{} after {} steps; last checkpoint {}; best val AUC@20 {:.2f}%; curves {}",
                 result.interrupted ? "stopped" : "finished", result.steps, result.last_checkpoint,
                 100 * std::max(0.0, result.best_val_auc20), result.curves_png);
    if (result.interrupted) spdlog::info("continue with: srpose train --resume {}", setup.out_dir);
  }
  return 0;
}

}  // namespace srpose::cli
