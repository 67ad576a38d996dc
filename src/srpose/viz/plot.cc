#include "srpose/viz/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"

namespace srpose::viz {
namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kBlack(0, 0, 0), kGrid(225, 225, 225), kWhite(255, 255, 255);

// The plotting area inside the picture and the data range it shows.
struct Frame {
  cv::Rect area;
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  cv::Point ToPixel(double x, double y) const {
    const double u = area.x + (x - x0) / (x1 - x0) * area.width;
    const double v = area.y + area.height - (y - y0) / (y1 - y0) * area.height;
    return {static_cast<int>(std::lround(u)), static_cast<int>(std::lround(v))};
  }
};

void CheckSize(int width, int height, const std::string& what) {
  SRPOSE_CHECK(width >= 200 && height >= 150 && width <= 8192 && height <= 8192, what,
               ": picture size must be within 200x150 .. 8192x8192 (got ", width, "x", height, ")");
}

std::string TickText(double v, double step) {
  char buf[32];
  const int decimals = step >= 1 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step))));
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, std::abs(v) < step * 1e-9 ? 0.0 : v);
  return buf;
}

void PutText(cv::Mat* image, const std::string& text, cv::Point at, double scale,
             const cv::Scalar& color, int thickness = 1) {
  cv::putText(*image, text, at, kFont, scale, color, thickness, cv::LINE_AA);
}

cv::Size TextSize(const std::string& text, double scale, int thickness = 1) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline);
}

void PutCentered(cv::Mat* image, const std::string& text, int cx, int y, double scale,
                 int thickness = 1) {
  PutText(image, text, {cx - TextSize(text, scale, thickness).width / 2, y}, scale, kBlack,
          thickness);
}

// Title, axis labels (the y label rotated), frame, grid and ticks.
void DrawAxes(cv::Mat* image, const Frame& f, const std::string& title, const std::string& x_label,
              const std::string& y_label, bool x_ticks) {
  PutCentered(image, title, image->cols / 2, 26, 0.65, 2);
  PutCentered(image, x_label, f.area.x + f.area.width / 2, image->rows - 12, 0.5);
  if (!y_label.empty()) {
    const cv::Size s = TextSize(y_label, 0.5);
    cv::Mat label(s.height + 8, s.width + 4, CV_8UC3, kWhite);
    PutText(&label, y_label, {2, s.height + 2}, 0.5, kBlack);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y = std::max(0, f.area.y + f.area.height / 2 - rotated.rows / 2);
    const cv::Rect roi(4, y, rotated.cols, std::min(rotated.rows, image->rows - y));
    rotated(cv::Rect(0, 0, roi.width, roi.height)).copyTo((*image)(roi));
  }
  const std::vector<double> yt = NiceTicks(f.y0, f.y1);
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1.0;
  for (double y : yt) {
    const cv::Point p = f.ToPixel(f.x0, y);
    cv::line(*image, p, {f.area.x + f.area.width, p.y}, kGrid, 1);
    const std::string text = TickText(y, ystep);
    PutText(image, text, {p.x - 6 - TextSize(text, 0.4).width, p.y + 4}, 0.4, kBlack);
  }
  if (x_ticks) {
    const std::vector<double> xt = NiceTicks(f.x0, f.x1, 8);
    const double xstep = xt.size() > 1 ? xt[1] - xt[0] : 1.0;
    for (double x : xt) {
      const cv::Point p = f.ToPixel(x, f.y0);
      cv::line(*image, {p.x, f.area.y}, p, kGrid, 1);
      PutCentered(image, TickText(x, xstep), p.x, p.y + 16, 0.4);
    }
  }
  cv::rectangle(*image, f.area, kBlack, 1);
}

void DrawLegend(cv::Mat* image, const Frame& f, const std::vector<std::string>& names) {
  if (names.empty()) return;
  int width = 0;
  for (const auto& n : names) width = std::max(width, TextSize(n, 0.45).width);
  const int row = 18;
  const cv::Rect box(f.area.x + f.area.width - width - 44, f.area.y + 8, width + 36,
                     row * static_cast<int>(names.size()) + 8);
  cv::rectangle(*image, box, kWhite, cv::FILLED);
  cv::rectangle(*image, box, cv::Scalar(160, 160, 160), 1);
  for (size_t i = 0; i < names.size(); ++i) {
    const int y = box.y + 4 + row * static_cast<int>(i) + row / 2;
    cv::line(*image, {box.x + 6, y}, {box.x + 24, y}, PaletteColor(i), 3, cv::LINE_AA);
    PutText(image, names[i], {box.x + 30, y + 5}, 0.45, kBlack);
  }
}

// Data range of the finite points, or [0, 1] when there are none.
void DataRange(const LinePlot& plot, bool x, double* lo, double* hi) {
  *lo = INFINITY, *hi = -INFINITY;
  for (const auto& s : plot.series) {
    for (size_t i = 0; i < s.xs.size(); ++i) {
      if (!std::isfinite(s.xs[i]) || !std::isfinite(s.ys[i])) continue;
      const double v = x ? s.xs[i] : s.ys[i];
      *lo = std::min(*lo, v), *hi = std::max(*hi, v);
    }
  }
  if (*lo > *hi) *lo = 0, *hi = 1;
  if (*hi - *lo < 1e-12) *lo -= 0.5, *hi += 0.5;
}

Frame MakeFrame(int width, int height) {
  Frame f;
  f.area = cv::Rect(78, 44, width - 78 - 22, height - 44 - 50);
  return f;
}

void Encode(const std::string& png, const cv::Mat& image) {
  std::vector<uchar> bytes;
  SRPOSE_CHECK(cv::imencode(".png", image, bytes), png, ": PNG encoding failed");
  WriteFileAtomic(png, std::string(bytes.begin(), bytes.end()));
}

}  // namespace

cv::Scalar PaletteColor(size_t i) {
  // Tableau 10, BGR.
  static const cv::Scalar kPalette[] = {
      {180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
      {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};
  return kPalette[i % 10];
}

std::vector<double> NiceTicks(double lo, double hi, int target) {
  SRPOSE_CHECK(std::isfinite(lo) && std::isfinite(hi) && hi > lo && target >= 2,
               "NiceTicks: bad range [", lo, ", ", hi, "] or target ", target);
  const double raw = (hi - lo) / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  std::vector<double> ticks;
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + step * 1e-9; v += step) {
    ticks.push_back(v);
  }
  return ticks;
}

cv::Mat RenderLinePlot(const LinePlot& plot) {
  CheckSize(plot.width, plot.height, "line plot '" + plot.title + "'");
  for (const auto& s : plot.series) {
    SRPOSE_CHECK(s.xs.size() == s.ys.size(), "line plot '", plot.title, "': series '", s.name,
                 "' has ", s.xs.size(), " x values but ", s.ys.size(), " y values");
  }
  Frame f = MakeFrame(plot.width, plot.height);
  DataRange(plot, true, &f.x0, &f.x1);
  DataRange(plot, false, &f.y0, &f.y1);
  const double margin = 0.05 * (f.y1 - f.y0);
  f.y0 -= margin, f.y1 += margin;
  if (std::isfinite(plot.x_min)) f.x0 = plot.x_min;
  if (std::isfinite(plot.x_max)) f.x1 = plot.x_max;
  if (std::isfinite(plot.y_min)) f.y0 = plot.y_min;
  if (std::isfinite(plot.y_max)) f.y1 = plot.y_max;
  SRPOSE_CHECK(f.x1 > f.x0 && f.y1 > f.y0, "line plot '", plot.title, "': empty axis range x [",
               f.x0, ", ", f.x1, "] y [", f.y0, ", ", f.y1, "]");
  cv::Mat image(plot.height, plot.width, CV_8UC3, kWhite);
  DrawAxes(&image, f, plot.title, plot.x_label, plot.y_label, true);
  cv::Mat canvas = image(f.area);  // lines are clipped to the plotting area
  std::vector<std::string> names;
  for (size_t k = 0; k < plot.series.size(); ++k) {
    const Series& s = plot.series[k];
    names.push_back(s.name);
    std::vector<cv::Point> run;
    auto flush = [&] {
      if (run.size() > 1) cv::polylines(canvas, run, false, PaletteColor(k), 2, cv::LINE_AA);
      if (run.size() == 1) cv::circle(canvas, run[0], 3, PaletteColor(k), cv::FILLED);
      run.clear();
    };
    for (size_t i = 0; i < s.xs.size(); ++i) {
      if (!std::isfinite(s.xs[i]) || !std::isfinite(s.ys[i])) {
        flush();
        continue;
      }
      const cv::Point p = f.ToPixel(s.xs[i], s.ys[i]) - f.area.tl();
      run.push_back(p);
      if (plot.markers) cv::circle(canvas, p, 3, PaletteColor(k), cv::FILLED);
    }
    flush();
  }
  DrawLegend(&image, f, names);
  return image;
}

cv::Mat RenderBarChart(const BarChart& chart) {
  CheckSize(chart.width, chart.height, "bar chart '" + chart.title + "'");
  SRPOSE_CHECK(!chart.categories.empty(), "bar chart '", chart.title, "': no categories");
  double lo = 0, hi = 0;
  std::vector<double> stack(chart.categories.size(), 0.0);
  for (const auto& s : chart.series) {
    SRPOSE_CHECK(s.values.size() == chart.categories.size(), "bar chart '", chart.title,
                 "': series '", s.name, "' has ", s.values.size(), " values for ",
                 chart.categories.size(), " categories");
    for (size_t c = 0; c < s.values.size(); ++c) {
      const double v = std::isfinite(s.values[c]) ? s.values[c] : 0.0;
      SRPOSE_CHECK(!chart.stacked || v >= 0, "bar chart '", chart.title,
                   "': stacked bars need values >= 0 (series '", s.name, "' has ", v, ")");
      stack[c] += v;
      lo = std::min(lo, v), hi = std::max(hi, chart.stacked ? stack[c] : v);
    }
  }
  Frame f = MakeFrame(chart.width, chart.height);
  f.x0 = 0, f.x1 = static_cast<double>(chart.categories.size());
  f.y0 = lo, f.y1 = hi > lo ? hi + 0.08 * (hi - lo) : lo + 1;
  cv::Mat image(chart.height, chart.width, CV_8UC3, kWhite);
  DrawAxes(&image, f, chart.title, "", chart.y_label, false);
  const size_t n = std::max<size_t>(1, chart.series.size());
  const double group = 0.8, bar = chart.stacked ? group : group / n;
  std::fill(stack.begin(), stack.end(), 0.0);
  for (size_t k = 0; k < chart.series.size(); ++k) {
    for (size_t c = 0; c < chart.categories.size(); ++c) {
      const double v = std::isfinite(chart.series[k].values[c]) ? chart.series[k].values[c] : 0.0;
      const double left = c + 0.1 + (chart.stacked ? 0.0 : k * bar);
      const double base = chart.stacked ? stack[c] : 0.0;
      stack[c] += v;
      cv::rectangle(image, f.ToPixel(left, base), f.ToPixel(left + bar, base + v), PaletteColor(k),
                    cv::FILLED);
    }
  }
  for (size_t c = 0; c < chart.categories.size(); ++c) {
    PutCentered(&image, chart.categories[c], f.ToPixel(c + 0.5, f.y0).x,
                f.area.y + f.area.height + 18, 0.45);
  }
  std::vector<std::string> names;
  for (const auto& s : chart.series) names.push_back(s.name);
  DrawLegend(&image, f, names);
  return image;
}

void WriteLinePlot(const std::string& png, const LinePlot& plot) {
  Encode(png, RenderLinePlot(plot));
}

void WriteBarChart(const std::string& png, const BarChart& chart) {
  Encode(png, RenderBarChart(chart));
}

}  // namespace srpose::viz
