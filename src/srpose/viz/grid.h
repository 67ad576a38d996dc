// A contact sheet of image pairs: one row per pair, both views scaled to one height, white
// gaps between them (docs pictures of a dataset split: `srpose data --grid`).
#pragma once

#include <opencv2/core.hpp>
#include <utility>
#include <vector>

namespace srpose::viz {

// 8-bit BGR images; every row is scaled to `row_height` pixels and padded to the widest.
cv::Mat PairGrid(const std::vector<std::pair<cv::Mat, cv::Mat>>& pairs, int row_height);

}  // namespace srpose::viz
