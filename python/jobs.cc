// srpose.Detector and the library jobs (train, evaluate, export_features) as the CLI's
// subcommands run them (srpose/jobs/jobs.h), plus the config, build and picture helpers.
#include "srpose/jobs/jobs.h"

#include <pybind11/stl.h>

#include <atomic>
#include <csignal>
#include <opencv2/imgcodecs.hpp>

#include "bindings.h"
#include "convert.h"
#include "srpose/api/pose_picture.h"
#include "srpose/api/public_types.h"
#include "srpose/core/build_info.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/runtime.h"
#include "srpose/features/registry.h"

namespace srpose::python {

namespace {

// A detector on its own, with the options it was made from.
struct StandaloneDetector {
  DetectorOptions options;
  std::unique_ptr<Detector> detector;
};

StandaloneDetector MakeDetectorArg(const std::string& name, const py::handle& checkpoint,
                                   const py::kwargs& options) {
  std::vector<std::string> overrides = {"detector.name=" + name};
  for (const auto& o : OverridesArg(options, "detector.")) overrides.push_back(o);
  StandaloneDetector d;
  d.options = ResolveConfig(ConfigSource{}, overrides, nullptr).detector;
  const auto path = checkpoint.is_none() ? std::optional<std::string>("") : PathArg(checkpoint);
  SRPOSE_CHECK(path, "checkpoint: expected a file path or None");
  d.detector = MakeStandaloneDetector(d.options, *path);
  return d;
}

py::dict Detect(const StandaloneDetector& d, const py::handle& image) {
  const cv::Mat pixels = ImageArg(Plain(image), "image");
  Features f;
  {
    py::gil_scoped_release released;
    f = d.detector->DetectOne(pixels);
  }
  return FeaturesDict(f);
}

// Set by SIGINT while a training runs from Python's main thread: the loop saves a checkpoint
// at the next step boundary. A signal handler reaches only process-wide state.
std::atomic<bool> g_interrupted{false};

// SIGINT stops the training (instead of Python's handler, which cannot run while the
// loop holds no GIL) for the lifetime of this object, in the main thread only.
class InterruptStopsTraining {
 public:
  InterruptStopsTraining() {
    const py::module_ threading = py::module_::import("threading");
    active_ = threading.attr("current_thread")().is(threading.attr("main_thread")());
    g_interrupted = false;
    if (active_) previous_ = std::signal(SIGINT, [](int) { g_interrupted = true; });
  }
  ~InterruptStopsTraining() {
    if (active_) std::signal(SIGINT, previous_);
  }
  InterruptStopsTraining(const InterruptStopsTraining&) = delete;
  InterruptStopsTraining& operator=(const InterruptStopsTraining&) = delete;

 private:
  bool active_ = false;
  void (*previous_)(int) = SIG_DFL;
};

struct TrainRun {
  TrainResult result;
  std::string out_dir;
};

TrainRun Train(const py::handle& config, const py::handle& set, const py::handle& out,
               const py::handle& init, const py::handle& resume, int threads, bool progress) {
  TrainRequest request;
  request.config = OptionalPathArg(config, "config");
  request.overrides = OverridesArg(set, "");
  request.init = OptionalPathArg(init, "init");
  request.resume = OptionalPathArg(resume, "resume");
  request.out_dir = OptionalPathArg(out, "out");
  request.distributed = DistributedFromEnvironment();  // torchrun's, when it started us
  request.distributed.Check();
  request.progress = progress;
  request.stop = &g_interrupted;
  TrainJob job = PrepareTrainJob(request);
  SetThreads(threads > 0 ? threads : DefaultThreads(job.distributed.world_size));
  InterruptStopsTraining interrupt;
  TrainRun run{{}, job.out_dir};
  {
    py::gil_scoped_release released;
    run.result = RunTrainJob(std::move(job));  // the job's checkpoint goes with it
  }
  if (g_interrupted) {
    PyErr_SetString(PyExc_KeyboardInterrupt,
                    ("training stopped after " + std::to_string(run.result.steps) +
                     " steps; continue with srpose.train(resume=\"" + run.out_dir + "\")")
                        .c_str());
    throw py::error_already_set();
  }
  return run;
}

py::dict SummaryRow(const eval::MethodSummary& s) {
  py::dict row, metrics;
  for (const auto& [key, value] : s.metrics) metrics[py::str(key)] = value;
  row["method"] = s.method, row["error_path"] = s.error_path;
  row["pairs"] = s.pairs, row["failed"] = s.failed, row["metrics"] = metrics;
  row["detect_ms"] = s.detect_ms, row["match_ms"] = s.match_ms, row["recover_ms"] = s.recover_ms;
  row["regress_ms"] = s.regress_ms, row["total_ms"] = s.total_ms;
  return row;
}

// `srpose eval`: the config's `eval` keys set by the arguments given, as --method, --split
// and --limit set them.
py::dict Evaluate(const std::optional<std::string>& config, const std::string& checkpoint,
                  const py::dict& eval_keys, const py::handle& set, const std::string& out,
                  const std::string& device, const std::optional<std::string>& precision,
                  int threads, bool progress, const std::string& submission) {
  ConfigSource user = config ? LoadConfigFile(*config) : ConfigSource{};
  ApplyOverrides(&user, OverridesArg(set, ""));
  ApplyOverrides(&user, OverridesArg(eval_keys, "eval."));
  const AppConfig resolved = ResolveConfig(user, {}, nullptr);
  SetThreads(threads);
  eval::EvalJob job = PrepareEvalJob(resolved, user, checkpoint, device, precision);
  job.out_dir = out;
  job.submission = submission;
  job.threads = threads;
  job.progress = progress;
  eval::EvalReport report;
  {
    py::gil_scoped_release released;
    report = eval::RunEvalJob(job);
  }
  py::list rows;
  for (const auto& row : report.rows) rows.append(SummaryRow(row));
  py::dict d;
  d["markdown"] = report.markdown, d["pictures"] = report.pictures, d["rows"] = rows;
  d["out_dir"] = out;
  return d;
}

py::dict ExportFeatures(const py::handle& config, const py::handle& out, const std::string& split,
                        const py::handle& set, size_t limit, bool progress) {
  const AppConfig resolved =
      ResolveConfig(OptionalPathArg(config, "config"), OverridesArg(set, ""), nullptr);
  FeatureExport job;
  job.data = resolved.data;
  job.detector = resolved.detector;
  job.cache_dir = resolved.cache_dir;
  job.split = split;
  job.out_dir = OptionalPathArg(out, "out");
  SRPOSE_CHECK(!job.out_dir.empty(), "out: name the folder to export to");
  job.limit = limit;
  job.progress = progress;
  FeatureExportResult result;
  {
    py::gil_scoped_release released;
    result = ExportFeaturePairs(job);
  }
  py::dict d;
  d["written"] = result.written, d["kept"] = result.kept;
  return d;
}

py::dict BuildInfoDict() {
  const BuildInfo info = ReadBuildInfo();
  py::dict d;
  d["srpose_version"] = info.srpose_version;
  d["libtorch_version"] = info.libtorch_version;
  d["cuda_compiled"] = info.cuda_compiled;
  d["cuda_version"] = info.cuda_version;
  d["blas"] = info.blas;
  d["blas_library"] = BlasLibrary();
  // Python's heap is glibc's unless Python was started with tcmalloc preloaded (README).
  d["malloc_library"] = MallocLibrary();
  d["gpus"] = VisibleGpus();
  return d;
}

// The table of detectors (features/registry.h), widths of their default options.
py::list DetectorTable() {
  py::list out;
  for (const DetectorSpec& spec : Detectors()) {
    DetectorOptions options;
    options.name = spec.name;
    py::dict d;
    d["name"] = spec.name;
    d["summary"] = spec.summary;
    d["descriptor_dim"] = spec.descriptor_dim(options);
    d["needs_weights"] = spec.needs_weights;
    d["bf16"] = spec.bf16;
    out.append(d);
  }
  return out;
}

// An 8- or 16-bit image as an HxW (one channel) or HxWxC array.
py::array ImageArray(const cv::Mat& image) {
  SRPOSE_CHECK(image.depth() == CV_8U || image.depth() == CV_16U,
               "only 8- and 16-bit images convert to arrays");
  const cv::Mat dense = image.isContinuous() ? image : image.clone();
  std::vector<py::ssize_t> shape = {dense.rows, dense.cols};
  if (dense.channels() > 1) shape.push_back(dense.channels());
  py::array out = dense.depth() == CV_16U ? py::array(py::dtype::of<uint16_t>(), shape)
                                          : py::array(py::dtype::of<uint8_t>(), shape);
  std::copy_n(dense.data, dense.total() * dense.elemSize(),
              static_cast<uchar*>(out.mutable_data()));
  return out;
}

py::array DrawEpipolar(const py::handle& image0, const py::handle& image1, const py::handle& K0,
                       const py::handle& K1, const PoseResult& pose, const py::handle& bbox0) {
  // In this order, so that the first bad argument is the one named.
  const cv::Mat first = ImageArg(Plain(image0), "image0");
  const cv::Mat second = ImageArg(Plain(image1), "image1");
  const cv::Matx33d k0 = IntrinsicsArg(Plain(K0), "K0");
  const cv::Matx33d k1 = IntrinsicsArg(Plain(K1), "K1");
  return ImageArray(DrawPosePicture(first, second, k0, k1, BoxArg(Plain(bbox0)), pose));
}

// An image array to a file whose extension names the format (.png, .jpg), atomically.
void WriteImage(const py::handle& file, const py::handle& image) {
  const std::string path = OptionalPathArg(file, "path");
  const cv::Mat pixels = ImageArg(Plain(image), "image");
  const size_t dot = path.rfind('.');
  SRPOSE_CHECK(dot != std::string::npos, path, ": name the format with an extension (.png, .jpg)");
  std::vector<uchar> bytes;
  bool encoded = false;
  try {
    encoded = cv::imencode(path.substr(dot), pixels, bytes);
  } catch (const cv::Exception&) {
  }
  SRPOSE_CHECK(encoded, path, ": cannot encode the image as ", path.substr(dot));
  WriteFileAtomic(path, std::string(bytes.begin(), bytes.end()));
}

}  // namespace

void BindDetector(py::module_& m) {
  py::class_<StandaloneDetector>(m, "Detector")
      .def(py::init(&MakeDetectorArg), py::arg("name") = "superpoint",
           py::arg("checkpoint") = py::none())
      .def("detect", &Detect, py::arg("image"))
      .def_property_readonly("name", [](const StandaloneDetector& d) { return d.detector->name(); })
      .def_property_readonly(
          "descriptor_dim",
          [](const StandaloneDetector& d) { return d.detector->descriptor_dim(); })
      .def_property_readonly("options", [](const StandaloneDetector& d) {
        return ConfigDict(WriteConfig(d.options));
      });
  m.def("detectors", &DetectorTable);
}

void BindJobs(py::module_& m) {
  py::class_<TrainRun>(m, "TrainRun")
      .def_property_readonly("steps", [](const TrainRun& r) { return r.result.steps; })
      .def_property_readonly("interrupted", [](const TrainRun& r) { return r.result.interrupted; })
      .def_property_readonly("best_val_auc20",
                             [](const TrainRun& r) { return r.result.best_val_auc20; })
      .def_property_readonly("last_checkpoint",
                             [](const TrainRun& r) { return r.result.last_checkpoint; })
      .def_property_readonly("curves_png", [](const TrainRun& r) { return r.result.curves_png; })
      .def_readonly("out_dir", &TrainRun::out_dir);
  m.def("train", &Train, py::arg("config") = py::none(), py::arg("set") = py::none(),
        py::arg("out") = py::none(), py::arg("init") = py::none(), py::arg("resume") = py::none(),
        py::arg("threads") = 0, py::arg("progress") = true);
  m.def("_evaluate", &Evaluate);
  m.def("export_features", &ExportFeatures, py::arg("config"), py::arg("out"),
        py::arg("split") = "test", py::arg("set") = py::none(), py::arg("limit") = 0,
        py::arg("progress") = true);
  m.def(
      "load_config",
      [](const py::handle& config, const py::handle& set) {
        std::string yaml;
        ResolveConfig(OptionalPathArg(config, "config"), OverridesArg(set, ""), &yaml);
        return ConfigDict(yaml);
      },
      py::arg("config") = py::none(), py::arg("set") = py::none());
  m.def("build_info", &BuildInfoDict);
  m.def("set_threads", &SetThreads, py::arg("threads"));
  m.def("get_threads", &Threads);
  m.def("draw_epipolar_lines", &DrawEpipolar, py::arg("image0"), py::arg("image1"), py::arg("K0"),
        py::arg("K1"), py::arg("pose"), py::arg("bbox0") = py::none());
  m.def("write_image", &WriteImage, py::arg("path"), py::arg("image"));
  m.def(
      "read_image",
      [](const py::handle& path) {
        const std::string file = OptionalPathArg(path, "path");
        return ImageArray(ReadImage(file));
      },
      py::arg("path"));
}

}  // namespace srpose::python
