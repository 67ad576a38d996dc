// Object model points for ADD / ADD-S (docs/DATA.md 9.4), in metres, object frame.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace srpose {

using PointList = std::vector<Eigen::Vector3d>;

// Whitespace text, one "x y z" point per line (HO3D / YCB points.xyz), metres.
PointList ReadXyzPoints(const std::string& path);
// Vertices of a PLY file (ascii or binary_little_endian; x, y, z float or double), each
// multiplied by `scale` (BOP models are in mm: scale 1e-3).
PointList ReadPlyPoints(const std::string& path, double scale);

// Reads each file once; safe to call from several threads.
class ObjectPointCache {
 public:
  const PointList& Get(const std::string& path,
                       const std::function<PointList(const std::string&)>& read) const;

 private:
  mutable std::mutex mutex_;
  mutable std::map<std::string, PointList> points_;
};

}  // namespace srpose
