#include "srpose/datasets/export.h"

#include <nlohmann/json.hpp>

#include "srpose/datasets/common.h"

namespace srpose {

namespace {

nlohmann::json Matrix(const Eigen::Matrix3d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return rows;
}

void CheckView(const PairView& view, const std::string& id) {
  if (!view.image_path.empty()) data::RequireFile(view.image_path, id + ": image");
  SRPOSE_CHECK(view.camera.width > 0 && view.camera.height > 0, id, ": image ", view.image_path,
               " has size ", view.camera.width, "x", view.camera.height);
  geometry::CheckIntrinsics(view.camera.K, id + ": " + view.image_path);
}

}  // namespace

std::string PairJsonLine(const PairSample& sample) {
  nlohmann::json row = {
      {"id", sample.id},
      {"scene", sample.scene},
      {"image0", sample.view0.image_path},
      {"image1", sample.view1.image_path},
      {"size0", {sample.view0.camera.width, sample.view0.camera.height}},
      {"size1", {sample.view1.camera.width, sample.view1.camera.height}},
      {"K0", Matrix(sample.view0.camera.K)},
      {"K1", Matrix(sample.view1.camera.K)},
      {"rotation", Matrix(sample.T_0to1.R)},
      {"translation", {sample.T_0to1.t[0], sample.T_0to1.t[1], sample.T_0to1.t[2]}},
  };
  if (sample.bbox0) {
    const auto& b = *sample.bbox0;
    row["bbox0"] = {b[0], b[1], b[2], b[3]};
  }
  return row.dump();
}

DatasetCheck CheckDataset(const PairDataset& dataset, size_t limit) {
  DatasetCheck check;
  const size_t n = limit == 0 ? dataset.Size() : std::min(limit, dataset.Size());
  for (size_t i = 0; i < n; ++i) {
    ++check.pairs;
    try {
      const PairSample sample = dataset.Get(i);
      const std::string id = "pair " + std::to_string(i) + " (" + sample.id + ")";
      CheckView(sample.view0, id);
      CheckView(sample.view1, id);
      geometry::CheckPose(sample.T_0to1, id);
      ++check.pairs_per_scene[sample.scene];
    } catch (const std::exception& e) {
      check.problems.push_back(e.what());
    }
  }
  return check;
}

}  // namespace srpose
