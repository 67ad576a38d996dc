#include <functional>
#include <map>

#include "datasets/common.h"
#include "datasets/feature_pairs.h"
#include "datasets/loaders.h"
#include "datasets/synthetic/synthetic.h"

namespace srpose {

std::unique_ptr<PairDataset> MakeDataset(const DataOptions& options, const std::string& split) {
  using Maker = std::function<std::unique_ptr<PairDataset>(const DataOptions&, const std::string&)>;
  static const std::map<std::string, Maker> makers = {
      {"synthetic", [](const DataOptions& o,
                       const std::string& s) { return MakeSyntheticDataset(o.synthetic, s); }},
      {"scannet", MakeScanNetDataset},
      {"megadepth", MakeMegaDepthDataset},
      {"matterport", MakeMatterportDataset},
      {"ho3d", MakeHO3DDataset},
      {"linemod", MakeLinemodDataset},
      {"mapfree", MakeMapFreeDataset},
      {"colmap", MakeColmapDataset},
      {"features", MakeFeaturePairsDataset},
  };
  data::CheckSplit(split);
  const auto it = makers.find(options.name);
  SRPOSE_CHECK(it != makers.end(), "data.name: unknown dataset '", options.name, "'");
  auto dataset = it->second(options, split);
  data::CheckNotEmpty(dataset->Size(), options.name + " " + data::Or(options.root, "(no root)"),
                      split);
  return dataset;
}

}  // namespace srpose
