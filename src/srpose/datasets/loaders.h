// One constructor per dataset layout (docs/DATA.md 2-7, custom COLMAP data); MakeDataset
// (datasets/pair.h) dispatches on data.name through the table of datasets/registry.h. Each
// throws srpose::Error naming the file and the reason for a missing or malformed file and
// for an empty split. The synthetic
// renderer has its own, MakeSyntheticDataset in datasets/synthetic/synthetic.h.
#pragma once

#include <memory>
#include <string>

#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"

namespace srpose {

std::unique_ptr<PairDataset> MakeScanNetDataset(const DataOptions& options,
                                                const std::string& split);
std::unique_ptr<PairDataset> MakeMegaDepthDataset(const DataOptions& options,
                                                  const std::string& split);
std::unique_ptr<PairDataset> MakeMatterportDataset(const DataOptions& options,
                                                   const std::string& split);
std::unique_ptr<PairDataset> MakeHO3DDataset(const DataOptions& options, const std::string& split);
std::unique_ptr<PairDataset> MakeLinemodDataset(const DataOptions& options,
                                                const std::string& split);
std::unique_ptr<PairDataset> MakeMapFreeDataset(const DataOptions& options,
                                                const std::string& split);
std::unique_ptr<PairDataset> MakeColmapDataset(const DataOptions& options,
                                               const std::string& split);

}  // namespace srpose
