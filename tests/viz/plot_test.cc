#include "srpose/viz/plot.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "srpose/core/error.h"
#include "testing/testing.h"

namespace srpose::viz {
namespace {

// Pixels of exactly `color` in the image.
int CountColor(const cv::Mat& image, const cv::Scalar& color) {
  cv::Mat mask;
  cv::inRange(image, color, color, mask);
  return cv::countNonZero(mask);
}

TEST(NiceTicks, OneTwoFiveSteps) {
  // [0, 1] with ~6 ticks: raw step 1/6 = 0.167 -> magnitude 0.1 -> 0.2 is the first 1-2-5
  // multiple >= 0.167, so 0, 0.2, ..., 1.0 (6 ticks).
  const auto t = NiceTicks(0, 1, 6);
  ASSERT_EQ(t.size(), 6u);
  EXPECT_NEAR(t[1], 0.2, 1e-12);
  EXPECT_NEAR(t.back(), 1.0, 1e-12);
  // [3, 47] with ~4: raw 11 -> magnitude 10 -> step 20: 20, 40.
  const auto u = NiceTicks(3, 47, 4);
  ASSERT_EQ(u.size(), 2u);
  EXPECT_DOUBLE_EQ(u[0], 20);
  EXPECT_DOUBLE_EQ(u[1], 40);
  EXPECT_THROW(NiceTicks(1, 1), Error);
}

TEST(LinePlot, DrawsEverySeriesInItsColour) {
  LinePlot plot;
  plot.title = "precision";
  plot.x_label = "threshold (deg)";
  plot.y_label = "fraction";
  plot.series = {{"a", {0, 1, 2, 3}, {0, 0.5, 0.7, 1}}, {"b", {0, 3}, {1, 0}}, {"empty", {}, {}}};
  const cv::Mat image = RenderLinePlot(plot);
  EXPECT_EQ(image.cols, plot.width);
  EXPECT_EQ(image.rows, plot.height);
  EXPECT_GT(CountColor(image, PaletteColor(0)), 100);
  EXPECT_GT(CountColor(image, PaletteColor(1)), 100);
  const std::string png = testing::TempDir() + "/plot.png";
  WriteLinePlot(png, plot);
  EXPECT_EQ(cv::imread(png).size(), image.size());
}

TEST(LinePlot, SkipsNonFinitePointsAndRefusesBadInput) {
  LinePlot plot;
  plot.series = {{"s", {0, 1, 2}, {NAN, INFINITY, NAN}}};
  const int non_finite = CountColor(RenderLinePlot(plot), PaletteColor(0));
  // Same picture as an empty series: only the legend swatch carries the colour.
  plot.series = {{"s", {}, {}}};
  EXPECT_EQ(non_finite, CountColor(RenderLinePlot(plot), PaletteColor(0)));
  plot.series = {{"s", {0, 1, 2}, {0, NAN, 1}}};  // a broken line: two single points
  EXPECT_GT(CountColor(RenderLinePlot(plot), PaletteColor(0)), non_finite);
  plot.series = {{"bad", {0, 1}, {0}}};
  EXPECT_THROW(RenderLinePlot(plot), Error);
  plot.series.clear();
  plot.width = 10;
  EXPECT_THROW(RenderLinePlot(plot), Error);
}

TEST(BarChart, GroupedAndStackedBarsAreProportional) {
  BarChart chart;
  chart.title = "time";
  chart.y_label = "ms";
  chart.categories = {"srpose", "sift"};
  chart.series = {{"detect", {10, 20}}, {"regress", {5, 0}}};
  const cv::Mat grouped = RenderBarChart(chart);
  const int detect = CountColor(grouped, PaletteColor(0));
  const int regress = CountColor(grouped, PaletteColor(1));
  // Equal bar widths: areas are proportional to the values, 30 vs 5 (plus legend swatches).
  EXPECT_NEAR(static_cast<double>(detect) / regress, 6.0, 1.0);
  chart.stacked = true;
  const cv::Mat stacked = RenderBarChart(chart);
  EXPECT_GT(CountColor(stacked, PaletteColor(0)), detect);  // stacked bars are wider
  chart.series[1].values = {1};
  EXPECT_THROW(RenderBarChart(chart), Error);
  chart.series[1].values = {-1, 0};
  EXPECT_THROW(RenderBarChart(chart), Error);
}

}  // namespace
}  // namespace srpose::viz
