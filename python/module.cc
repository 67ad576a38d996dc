// The srpose Python module (_srpose; python/srpose/__init__.py is its face): the public
// PoseEstimator, the detectors and the library jobs, numpy in and out. Each call converts
// its arguments with the GIL held (copies), then computes without it, so that Python
// threads run estimates concurrently (PoseEstimator is immutable and thread-safe).
#include <c10/util/Exception.h>
#include <pybind11/stl.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <chrono>
#include <opencv2/core/utils/logger.hpp>

#include "bindings.h"
#include "convert.h"
#include "srpose/api/serving.h"
#include "srpose/core/error.h"
#include "srpose/jobs/jobs.h"
#include "srpose/model/checkpoint.h"

namespace srpose::python {

namespace {

// Errors keep the one line the CLI prints; Python's own exceptions pass through.
// Raises srpose.Error with `message`. The CUDA build compiles against the wheel's pybind11 3
// (its headers come first on the include path), the default build against Debian's 2.10:
// set_error (2.12+) replaced calling the exception object.
void Raise(py::exception<Error>& error, const std::string& message) {
#if PYBIND11_VERSION_HEX >= 0x020C0000
  py::set_error(error, message.c_str());
#else
  error(message.c_str());
#endif
}

void RegisterErrors(py::module_& m) {
  static py::exception<Error> error(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const py::builtin_exception&) {
      throw;
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const c10::Error& e) {
      Raise(error, FirstLine(e.what_without_backtrace()));
    } catch (const std::exception& e) {
      Raise(error, FirstLine(e.what()));
    }
  });
}

py::dict Timings(const PoseResult& r) {
  py::dict t;
  t["decode_ms"] = r.decode_ms, t["detect_ms"] = r.detect_ms, t["regress_ms"] = r.regress_ms;
  return t;
}

void BindPose(py::module_& m) {
  py::class_<PoseResult>(m, "Pose", "A relative pose: X1 = R X0 + t (camera 1 from camera 0)")
      .def_property_readonly("R",
                             [](const PoseResult& r) {
                               py::array_t<double> R({3, 3});
                               std::copy_n(r.R_0to1.val, 9, R.mutable_data());
                               return R;
                             })
      .def_property_readonly("t",
                             [](const PoseResult& r) {
                               py::array_t<double> t(3);
                               std::copy_n(r.t_0to1.val, 3, t.mutable_data());
                               return t;
                             })
      .def_readonly("valid", &PoseResult::valid)
      .def_readonly("reason", &PoseResult::reason)
      .def_readonly("refused", &PoseResult::refused)
      .def_readonly("num_keypoints0", &PoseResult::num_keypoints0)
      .def_readonly("num_keypoints1", &PoseResult::num_keypoints1)
      .def_readonly("num_used0", &PoseResult::num_used0)
      .def_property_readonly("keypoints0",
                             [](const PoseResult& r) { return PointsArray(r.keypoints0); })
      .def_property_readonly("keypoints1",
                             [](const PoseResult& r) { return PointsArray(r.keypoints1); })
      .def_property_readonly(
          "used0",
          [](const PoseResult& r) { return py::array_t<int>(r.used0.size(), r.used0.data()); })
      .def_property_readonly("attention01",
                             [](const PoseResult& r) -> py::object {
                               if (r.attention01.empty()) return py::none();
                               py::array_t<float> a({r.attention01.rows, r.attention01.cols});
                               std::copy_n(r.attention01.ptr<float>(), r.attention01.total(),
                                           a.mutable_data());
                               return a;
                             })
      .def_property_readonly("timings", &Timings)
      .def("__repr__", [](const PoseResult& r) {
        return r.valid ? "<srpose.Pose valid, " + std::to_string(r.num_keypoints0) + "/" +
                             std::to_string(r.num_keypoints1) + " keypoints>"
                       : "<srpose.Pose invalid: " + r.reason + ">";
      });
}

// The detector a checkpoint records, under the `detector.*` overrides given, as
// `srpose infer` serves it.
PoseEstimator MakeEstimator(const py::handle& checkpoint_path,
                            const std::optional<std::string>& device,
                            const std::optional<std::string>& precision,
                            const py::kwargs& detector) {
  const auto path = PathArg(checkpoint_path);
  SRPOSE_CHECK(path, "checkpoint: expected a file path");
  const Checkpoint checkpoint = LoadCheckpoint(*path);
  ServingRequest request;
  ApplyOverrides(&request.user, OverridesArg(detector, "detector."));
  if (device) ApplyOverrides(&request.user, {"detector.device=" + *device});
  request.precision = precision;
  return ServeCheckpoint(checkpoint, *path, request);
}

// What a pair needs beside its images or features: both intrinsics and the optional box.
struct Calibration {
  cv::Matx33d K0, K1;
  std::optional<Box> box0;
};

Calibration CalibrationArg(const py::handle& K0, const py::handle& K1, const py::handle& bbox0) {
  return {IntrinsicsArg(Plain(K0), "K0"), IntrinsicsArg(Plain(K1), "K1"), BoxArg(Plain(bbox0))};
}

PairRequest RequestArg(const py::handle& item, size_t index) {
  SRPOSE_CHECK(py::isinstance<py::dict>(item), "pairs[", index,
               "]: expected a dict with image0, image1, K0, K1 [, bbox0, name]");
  const py::dict d = py::reinterpret_borrow<py::dict>(item);
  for (const char* key : {"image0", "image1", "K0", "K1"})
    SRPOSE_CHECK(d.contains(key), "pairs[", index, "]: ", key, " is missing");
  PairRequest r;
  r.name = d.contains("name") ? py::str(d["name"]).cast<std::string>()
                              : "pairs[" + std::to_string(index) + "]";
  auto image = [&](const char* key, std::string* file, cv::Mat* pixels) {
    const py::object value = Plain(d[key]);
    if (const auto path = PathArg(value)) {
      *file = *path;
    } else {  // the same array object in several pairs is one image, detected once
      *pixels = ImageArg(value, r.name + "." + key);
      *file = "<array " + std::to_string(reinterpret_cast<uintptr_t>(value.ptr())) + ">";
    }
  };
  image("image0", &r.image0, &r.pixels0);
  image("image1", &r.image1, &r.pixels1);
  r.K0 = IntrinsicsArg(Plain(d["K0"]), r.name + ".K0");
  r.K1 = IntrinsicsArg(Plain(d["K1"]), r.name + ".K1");
  if (d.contains("bbox0")) r.box0 = BoxArg(Plain(d["bbox0"]));
  return r;
}

std::vector<PoseResult> EstimateBatch(const PoseEstimator& est, const py::iterable& pairs,
                                      int lookahead, bool skip_bad, bool attention) {
  std::vector<PairRequest> requests;
  for (const py::handle item : pairs) requests.push_back(RequestArg(item, requests.size()));
  BatchOptions options;
  options.lookahead = lookahead, options.skip_bad = skip_bad, options.attention = attention;
  options.Check();
  py::gil_scoped_release released;
  return est.EstimateBatch(requests, options);
}

// The C++ API's own time for what estimate() does from two files (read, check, estimate),
// for the benchmark of the binding's overhead.
std::vector<double> TimeEstimate(const PoseEstimator& est, const std::string& path0,
                                 const std::string& path1, const py::handle& K0,
                                 const py::handle& K1, int runs) {
  const cv::Matx33d k0 = IntrinsicsArg(K0, "K0"), k1 = IntrinsicsArg(K1, "K1");
  py::gil_scoped_release released;
  std::vector<double> ms;
  for (int i = 0; i < runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const cv::Mat image0 = ReadCheckedImage(path0), image1 = ReadCheckedImage(path1);
    const PoseResult r = est.Estimate(image0, k0, image1, k1);
    SRPOSE_CHECK(r.valid, "bench: ", r.reason);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                     .count());
  }
  return ms;
}

constexpr const char* kEstimatorDoc = R"(A checkpoint served with the detector it records.

PoseEstimator(checkpoint, device=None, precision=None, **detector): any other keyword is a
`detector.*` config key laid over the recorded detector, e.g. max_keypoints=2048 (checked as
the config checks it). device None keeps the recorded device (the CPU unless it names one);
precision None is fp32, and a given one also sets SuperPoint's / DISK's, as
`srpose infer --precision` does.

estimate(image0, image1, K0, K1, bbox0=None) -> Pose: images are file paths or HxW(x3/x4)
    uint8 / uint16 arrays (BGR).
estimate_batch(pairs, lookahead=1, skip_bad=False, attention=False) -> [Pose]: dicts with
    image0, image1, K0, K1 (bbox0, name); a file, or one array object, shared by several
    pairs is read and detected once.
regress(feats0, feats1, K0, K1, bbox0=None) -> Pose: LightGlue-style dicts with keypoints
    [N, 2] and descriptors [N, D] (a batch of one allowed), image_size (w, h) optional.)";

void BindEstimator(py::module_& m) {
  py::class_<PoseEstimator>(m, "PoseEstimator", kEstimatorDoc)
      .def(py::init(&MakeEstimator), py::arg("checkpoint"), py::arg("device") = py::none(),
           py::arg("precision") = py::none())
      .def(
          "estimate",
          [](const PoseEstimator& est, const py::handle& image0, const py::handle& image1,
             const py::handle& K0, const py::handle& K1, const py::handle& bbox0) {
            const cv::Mat i0 = ImageArg(Plain(image0), "image0");
            const cv::Mat i1 = ImageArg(Plain(image1), "image1");
            const Calibration c = CalibrationArg(K0, K1, bbox0);
            py::gil_scoped_release released;
            return est.Estimate(i0, c.K0, i1, c.K1, c.box0);
          },
          py::arg("image0"), py::arg("image1"), py::arg("K0"), py::arg("K1"),
          py::arg("bbox0") = py::none())
      .def("estimate_batch", &EstimateBatch, py::arg("pairs"), py::arg("lookahead") = 1,
           py::arg("skip_bad") = false, py::arg("attention") = false)
      .def(
          "regress",
          [](const PoseEstimator& est, const py::handle& feats0, const py::handle& feats1,
             const py::handle& K0, const py::handle& K1, const py::handle& bbox0) {
            const ViewFeatures f0 = FeaturesArg(PlainDict(feats0), "feats0");
            const ViewFeatures f1 = FeaturesArg(PlainDict(feats1), "feats1");
            const Calibration c = CalibrationArg(K0, K1, bbox0);
            py::gil_scoped_release released;
            return est.EstimateFromFeatures(f0, c.K0, f1, c.K1, c.box0);
          },
          py::arg("feats0"), py::arg("feats1"), py::arg("K0"), py::arg("K1"),
          py::arg("bbox0") = py::none())
      .def_property_readonly("object_task", &PoseEstimator::object_task)
      .def_property_readonly("descriptor_dim", &PoseEstimator::descriptor_dim)
      .def_property_readonly(
          "detector",
          [](const PoseEstimator& est) { return ConfigDict(WriteConfig(est.detector_options())); })
      .def("_time_estimate", &TimeEstimate);
}

}  // namespace

}  // namespace srpose::python

PYBIND11_MODULE(_srpose, m) {
  using namespace srpose::python;
  m.doc() = "srpose: two-view relative pose with SRPose (C++ / LibTorch core)";
  // Logs and progress go to stderr, as the CLI's progress does; SRPOSE_LOG sets the level.
  spdlog::set_default_logger(spdlog::stderr_color_mt("srpose"));
  spdlog::set_pattern("[%H:%M:%S %^%l%$] %v");
  if (const char* level = std::getenv("SRPOSE_LOG"))
    spdlog::set_level(spdlog::level::from_str(level));
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_ERROR);
  RegisterErrors(m);
  BindPose(m);
  BindEstimator(m);
  BindDetector(m);
  BindJobs(m);
}
