#include "srpose/viz/grid.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "srpose/core/error.h"

namespace srpose::viz {
namespace {

const cv::Scalar kGapColour(255, 255, 255);  // white
constexpr int kGap = 6;

cv::Mat Row(const std::pair<cv::Mat, cv::Mat>& pair, int height) {
  std::vector<cv::Mat> parts;
  for (const cv::Mat* m : {&pair.first, &pair.second}) {
    SRPOSE_CHECK(!m->empty() && m->type() == CV_8UC3, "pair grid: images must be 8-bit BGR");
    cv::Mat scaled;
    cv::resize(*m, scaled, cv::Size(m->cols * height / m->rows, height), 0, 0, cv::INTER_AREA);
    parts.push_back(scaled);
    parts.push_back(cv::Mat(height, kGap, CV_8UC3, kGapColour));
  }
  cv::Mat row;
  cv::hconcat(parts, row);
  return row;
}

}  // namespace

cv::Mat PairGrid(const std::vector<std::pair<cv::Mat, cv::Mat>>& pairs, int row_height) {
  SRPOSE_CHECK(!pairs.empty() && row_height > 0, "pair grid: no pairs or a bad row height");
  std::vector<cv::Mat> rows;
  for (const auto& p : pairs) rows.push_back(Row(p, row_height));
  int width = 0;
  for (const cv::Mat& r : rows) width = std::max(width, r.cols);
  for (cv::Mat& r : rows) {
    cv::copyMakeBorder(r, r, 0, kGap, 0, width - r.cols, cv::BORDER_CONSTANT, kGapColour);
  }
  cv::Mat grid;
  cv::vconcat(rows, grid);
  return grid;
}

}  // namespace srpose::viz
