// Options of the pair datasets (config section `data`).
#pragma once

#include <string>

#include "srpose/core/config.h"

namespace srpose {

struct DataOptions {
  std::string name = "synthetic";
  std::string root;   // dataset folder
  std::string index;  // index folder or file (dataset specific)

  template <class V>
  void Visit(V& v) {
    v.Choice("name", name,
             {"synthetic", "scannet", "matterport", "megadepth", "ho3d", "linemod", "mapfree",
              "colmap"},
             "dataset loader");
    v.Field("root", root, "dataset folder");
    v.Field("index", index, "index folder or file");
  }
  void Check() const {}
};

}  // namespace srpose
