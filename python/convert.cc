#include "convert.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <regex>
#include <sstream>

#include "srpose/core/error.h"

namespace srpose::python {

namespace {

std::string ShapeText(const py::array& a) {
  std::ostringstream out;
  out << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) out << (i ? ", " : "") << a.shape(i);
  out << (a.ndim() == 1 ? ",)" : ")");
  return out.str();
}

std::string Described(const py::array& a) {
  return py::str(a.dtype()).cast<std::string>() + " array of shape " + ShapeText(a);
}

// `value` as an array of doubles, or an error naming `what` and `expected`.
py::array_t<double> Numbers(const py::handle& value, const std::string& what,
                            const std::string& expected) {
  const py::array any = py::array::ensure(value);
  const bool numeric =
      any && (any.dtype().kind() == 'f' || any.dtype().kind() == 'i' || any.dtype().kind() == 'u');
  SRPOSE_CHECK(numeric, what, ": expected ", expected, ", got ",
               any ? Described(any) : py::str(py::type::of(value)).cast<std::string>());
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(any);
}

// `value` as a C-contiguous float32 [rows, cols] array; a leading batch of one is dropped.
py::array_t<float> Matrix(const py::handle& value, const std::string& what, int64_t cols) {
  const py::array any = py::array::ensure(value);
  const std::string expected = cols > 0 ? "an [N, " + std::to_string(cols) + "] float array"
                                        : std::string("an [N, D] float array");
  SRPOSE_CHECK(any && any.dtype().kind() == 'f', what, ": expected ", expected, ", got ",
               any ? Described(any) : py::str(py::type::of(value)).cast<std::string>());
  py::array a = any;
  if (a.ndim() == 3 && a.shape(0) == 1) a = a.attr("reshape")(a.shape(1), a.shape(2));
  SRPOSE_CHECK(a.ndim() == 2 && (cols <= 0 || a.shape(1) == cols), what, ": expected ", expected,
               ", got ", Described(any));
  return py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
}

// A plain YAML scalar as the config reader would type it: bool, int, float, None or str.
py::object Scalar(const YAML::Node& node) {
  const std::string text = node.Scalar();
  if (node.Tag() == "!") return py::str(text);  // quoted: a string
  if (text == "true" || text == "false") return py::bool_(text == "true");
  if (text.empty() || text == "~" || text == "null") return py::none();
  if (std::regex_match(text, std::regex("[-+]?[0-9]+"))) return py::int_(std::stoll(text));
  if (text == ".inf" || text == "-.inf" || text == ".nan") {
    const double inf = std::numeric_limits<double>::infinity();
    return py::float_(text == ".nan" ? std::nan("") : text[0] == '-' ? -inf : inf);
  }
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (end && *end == '\0' && end != text.c_str()) return py::float_(value);
  return py::str(text);
}

py::object NodeValue(const YAML::Node& node) {
  if (node.IsMap()) {
    py::dict d;
    for (const auto& kv : node) d[py::str(kv.first.Scalar())] = NodeValue(kv.second);
    return std::move(d);
  }
  if (node.IsSequence()) {
    py::list l;
    for (const auto& item : node) l.append(NodeValue(item));
    return std::move(l);
  }
  if (node.IsNull()) return py::none();
  return Scalar(node);
}

// One override value as YAML text.
std::string OverrideText(const py::handle& value, const std::string& key) {
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>() ? "true" : "false";
  if (py::isinstance<py::int_>(value) || py::isinstance<py::str>(value))
    return py::str(value).cast<std::string>();
  if (py::isinstance<py::float_>(value)) {
    const double v = value.cast<double>();
    if (std::isnan(v)) return ".nan";
    if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
    return py::repr(value).cast<std::string>();
  }
  if (py::isinstance<py::list>(value) || py::isinstance<py::tuple>(value)) {
    std::string text = "[";
    for (const py::handle item : value)
      text += (text.size() > 1 ? ", " : "") + OverrideText(item, key);
    return text + "]";
  }
  SRPOSE_FAIL(key, ": expected a bool, number, string or list, got ",
              py::str(py::type::of(value)).cast<std::string>());
}

}  // namespace

py::object Plain(const py::handle& value) {
  if (py::hasattr(value, "detach") && py::hasattr(value, "numpy"))
    return value.attr("detach")().attr("cpu")().attr("numpy")();
  return py::reinterpret_borrow<py::object>(value);
}

py::object PlainDict(const py::handle& value) {
  if (!py::isinstance<py::dict>(value)) return py::reinterpret_borrow<py::object>(value);
  py::dict out;
  for (const auto& [key, item] : py::reinterpret_borrow<py::dict>(value)) out[key] = Plain(item);
  return std::move(out);
}

py::dict ConfigDict(const std::string& yaml) {
  return py::reinterpret_borrow<py::dict>(NodeValue(YAML::Load(yaml)));
}

std::vector<std::string> OverridesArg(const py::handle& values, const std::string& prefix) {
  std::vector<std::string> out;
  if (values.is_none()) return out;
  SRPOSE_CHECK(py::isinstance<py::dict>(values), "set: expected a dict {key: value}, got ",
               py::str(py::type::of(values)).cast<std::string>());
  for (const auto& [key, value] : py::reinterpret_borrow<py::dict>(values)) {
    const std::string name = prefix + py::str(key).cast<std::string>();
    out.push_back(name + "=" + OverrideText(value, name));
  }
  return out;
}

std::string FirstLine(const std::string& message) { return message.substr(0, message.find('\n')); }

std::optional<std::string> PathArg(const py::handle& value) {
  if (py::isinstance<py::str>(value)) return value.cast<std::string>();
  if (py::hasattr(value, "__fspath__")) {
    const py::object path = value.attr("__fspath__")();
    if (py::isinstance<py::str>(path)) return path.cast<std::string>();
  }
  return std::nullopt;
}

std::string OptionalPathArg(const py::handle& value, const std::string& what) {
  if (value.is_none()) return "";
  const auto path = PathArg(value);
  SRPOSE_CHECK(path, what, ": expected a file path or None, got ",
               py::str(py::type::of(value)).cast<std::string>());
  return *path;
}

cv::Mat ReadCheckedImage(const std::string& path) {
  const cv::Mat image = ReadImage(path);
  features::CheckImage(image, path);
  return image;
}

cv::Mat ImageArg(const py::handle& value, const std::string& what) {
  if (const auto path = PathArg(value)) return ReadCheckedImage(*path);
  const py::array a = py::array::ensure(value);
  const std::string expected =
      "a file path or an HxW, HxWx3 (BGR) or HxWx4 (BGRA) uint8 or uint16 array";
  SRPOSE_CHECK(a, what, ": expected ", expected, ", got ",
               py::str(py::type::of(value)).cast<std::string>());
  const bool u8 = a.dtype().is(py::dtype::of<uint8_t>());
  const bool u16 = a.dtype().is(py::dtype::of<uint16_t>());
  const int channels = a.ndim() == 3 ? static_cast<int>(a.shape(2)) : 1;
  SRPOSE_CHECK((u8 || u16) && (a.ndim() == 2 || a.ndim() == 3) &&
                   (channels == 1 || channels == 3 || channels == 4),
               what, ": expected ", expected, ", got ", Described(a));
  const py::array c = py::array::ensure(a, py::array::c_style);
  const int type = CV_MAKETYPE(u8 ? CV_8U : CV_16U, channels);
  const cv::Mat view(static_cast<int>(c.shape(0)), static_cast<int>(c.shape(1)), type,
                     const_cast<void*>(c.data()));
  cv::Mat image = view.clone();
  features::CheckImage(image, what);
  return image;
}

cv::Matx33d IntrinsicsArg(const py::handle& value, const std::string& what) {
  const std::string expected = "a 3x3 matrix or (fx, fy, cx, cy)";
  const py::array_t<double> a = Numbers(value, what, expected);
  if (a.ndim() == 1 && a.shape(0) == 4) {
    const double* v = a.data();
    return MakeK(v[0], v[1], v[2], v[3]);
  }
  SRPOSE_CHECK(a.ndim() == 2 && a.shape(0) == 3 && a.shape(1) == 3, what, ": expected ", expected,
               ", got shape ", ShapeText(a));
  cv::Matx33d K;
  for (int i = 0; i < 9; ++i) K.val[i] = a.data()[i];
  return K;
}

std::optional<Box> BoxArg(const py::handle& value) {
  if (value.is_none()) return std::nullopt;
  const py::array_t<double> a = Numbers(value, "bbox0", "(x0, y0, x1, y1)");
  SRPOSE_CHECK(a.ndim() == 1 && a.shape(0) == 4, "bbox0: expected (x0, y0, x1, y1), got shape ",
               ShapeText(a));
  const double* v = a.data();
  return Box{v[0], v[1], v[2], v[3]};
}

ViewFeatures FeaturesArg(const py::handle& value, const std::string& what) {
  SRPOSE_CHECK(py::isinstance<py::dict>(value), what,
               ": expected a dict with keypoints and descriptors");
  const py::dict d = py::reinterpret_borrow<py::dict>(value);
  for (const char* key : {"keypoints", "descriptors"})
    SRPOSE_CHECK(d.contains(key), what, ": ", key, " is missing");
  const py::array_t<float> kp = Matrix(d["keypoints"], what + ".keypoints", 2);
  const py::array_t<float> desc = Matrix(d["descriptors"], what + ".descriptors", 0);
  SRPOSE_CHECK(kp.shape(0) == desc.shape(0), what, ": ", kp.shape(0), " keypoints but ",
               desc.shape(0), " descriptors");
  ViewFeatures f;
  for (py::ssize_t i = 0; i < kp.shape(0); ++i) f.keypoints.emplace_back(kp.at(i, 0), kp.at(i, 1));
  f.descriptors = cv::Mat(static_cast<int>(desc.shape(0)), static_cast<int>(desc.shape(1)), CV_32F,
                          const_cast<float*>(desc.data()))
                      .clone();
  if (d.contains("image_size") && !d["image_size"].is_none()) {
    py::array_t<double> size = Numbers(d["image_size"], what + ".image_size", "(width, height)");
    if (size.ndim() == 2 && size.shape(0) == 1) size = size.attr("reshape")(size.shape(1));
    SRPOSE_CHECK(size.ndim() == 1 && size.shape(0) == 2, what,
                 ".image_size: expected (width, height), got shape ", ShapeText(size));
    f.image_size = cv::Size(static_cast<int>(size.at(0)), static_cast<int>(size.at(1)));
  }
  return f;
}

py::array_t<float> PointsArray(const std::vector<cv::Point2f>& points) {
  py::array_t<float> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{2}});
  auto v = out.mutable_unchecked<2>();
  for (size_t i = 0; i < points.size(); ++i) v(i, 0) = points[i].x, v(i, 1) = points[i].y;
  return out;
}

py::array_t<float> TensorArray(const torch::Tensor& tensor) {
  const torch::Tensor t = tensor.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  std::vector<py::ssize_t> shape(t.sizes().begin(), t.sizes().end());
  py::array_t<float> out(shape);
  std::copy_n(t.data_ptr<float>(), t.numel(), out.mutable_data());
  return out;
}

py::dict FeaturesDict(const Features& features) {
  py::dict d;
  d["keypoints"] = TensorArray(features.keypoints);
  d["scores"] = TensorArray(features.scores);
  d["descriptors"] = TensorArray(features.descriptors);
  py::array_t<int64_t> size(2);
  size.mutable_at(0) = features.width, size.mutable_at(1) = features.height;
  d["image_size"] = size;
  return d;
}

}  // namespace srpose::python
