// Plots drawn with OpenCV only (no plotting library): line plots with several series, axes,
// "nice" 1-2-5 ticks, a legend and a title, and grouped or stacked bar charts.
//
// Used for training curves (loss / AUC per epoch), precision-vs-threshold curves of the
// evaluator and the per-stage time breakdown. Non-finite points are skipped (a line breaks
// there); empty series are allowed and only appear in the legend.
#pragma once

#include <limits>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace srpose::viz {

struct Series {
  std::string name;
  std::vector<double> xs, ys;  // same length
};

struct LinePlot {
  std::string title, x_label, y_label;
  std::vector<Series> series;
  int width = 800;  // pixels of the whole picture
  int height = 500;
  // Axis ranges; NaN means "from the data" (with a small margin for y).
  double x_min = std::numeric_limits<double>::quiet_NaN();
  double x_max = std::numeric_limits<double>::quiet_NaN();
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
  bool markers = false;  // draw a dot at every point
};

struct BarSeries {
  std::string name;
  std::vector<double> values;  // one per category
};

struct BarChart {
  std::string title, y_label;
  std::vector<std::string> categories;  // x-axis groups
  std::vector<BarSeries> series;        // one bar (or stack segment) per category
  bool stacked = false;                 // stack the series instead of placing them side by side
  int width = 800;
  int height = 500;
};

// Renders into a BGR 8-bit image; throws srpose::Error on malformed input (mismatched
// lengths, a size under 200 x 150 pixels).
cv::Mat RenderLinePlot(const LinePlot& plot);
cv::Mat RenderBarChart(const BarChart& chart);
// Renders and writes a PNG atomically.
void WriteLinePlot(const std::string& png, const LinePlot& plot);
void WriteBarChart(const std::string& png, const BarChart& chart);

// Tick positions covering [lo, hi] with a 1-2-5 step, about `target` of them.
std::vector<double> NiceTicks(double lo, double hi, int target = 6);
// The i-th colour of the shared palette (BGR), cycling.
cv::Scalar PaletteColor(size_t i);

}  // namespace srpose::viz
