// numpy and Python values to srpose's types and back, for the Python module. Every
// conversion runs with the GIL held and copies, so that the computation after it can run
// without the GIL while the caller's arrays change; a value of the wrong kind throws
// srpose::Error naming the argument.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <optional>
#include <string>

#include "srpose/features/detector.h"
#include "srpose/srpose.h"

namespace srpose::python {

namespace py = pybind11;

// Tensors (torch, when the caller uses it) as numpy, without importing torch here; any
// other value as it is. PlainDict does the same to each value of a dict.
py::object Plain(const py::handle& value);
py::object PlainDict(const py::handle& value);

// A config (or section) written as YAML by WriteConfig, as nested dicts of Python values.
py::dict ConfigDict(const std::string& yaml);

// "key=value" overrides from a dict {key: value} (None: none), formatted as YAML scalars
// and flow sequences for ApplyOverrides, each key under `prefix` ("" or e.g. "detector.").
std::vector<std::string> OverridesArg(const py::handle& values, const std::string& prefix);

// The first line of an error message: what the CLI prints after "srpose: error: ".
std::string FirstLine(const std::string& message);

// A file path (str or os.PathLike) as a string; nullopt for any other value.
std::optional<std::string> PathArg(const py::handle& value);
// A path argument that may be None (then ""); any other value throws naming `what`.
std::string OptionalPathArg(const py::handle& value, const std::string& what);

// An image file read as stored and checked, named by its path (as `srpose infer` does).
cv::Mat ReadCheckedImage(const std::string& path);
// An image: a path (read as stored, checked and named by its file, as `srpose infer`
// does), or an HxW, HxWx1, HxWx3 (BGR) or HxWx4 (BGRA) uint8 or uint16 array.
cv::Mat ImageArg(const py::handle& value, const std::string& what);
// A 3x3 intrinsic matrix, or (fx, fy, cx, cy).
cv::Matx33d IntrinsicsArg(const py::handle& value, const std::string& what);
// None, or a box (x0, y0, x1, y1) in pixels of image 0.
std::optional<Box> BoxArg(const py::handle& value);
// A LightGlue-style dict: keypoints [N, 2] and descriptors [N, D] (a leading batch of one
// allowed), image_size (w, h) optional.
ViewFeatures FeaturesArg(const py::handle& value, const std::string& what);

py::array_t<float> PointsArray(const std::vector<cv::Point2f>& points);
// A float32 CPU copy of a tensor, in its shape.
py::array_t<float> TensorArray(const torch::Tensor& tensor);
// keypoints, scores, descriptors and image_size of one image's features.
py::dict FeaturesDict(const Features& features);

}  // namespace srpose::python
