#include "srpose/datasets/registry.h"

#include "srpose/core/registry.h"
#include "srpose/datasets/common.h"
#include "srpose/datasets/feature_pairs.h"
#include "srpose/datasets/loaders.h"
#include "srpose/datasets/synthetic/synthetic.h"

namespace srpose {
namespace {

std::function<std::string(const DataOptions&)> Fixed(const char* benchmark) {
  return [benchmark](const DataOptions&) { return std::string(benchmark); };
}

std::vector<DatasetSpec> BuiltIn() {
  const auto synthetic_benchmark = [](const DataOptions& o) {
    return o.synthetic.task == "scene" ? std::string("synthetic") : "synthetic-" + o.synthetic.task;
  };
  return {
      {"synthetic", "the built-in renderer: scene, object or map-free pairs (data.synthetic)",
       PairContent::kImages, true,
       [](const DataOptions& o, const std::string& split) {
         return MakeSyntheticDataset(o.synthetic, split);
       },
       synthetic_benchmark, [](const DataOptions& o) { return "synthetic-" + o.synthetic.task; }},
      {"synthetic_keypoints", "keypoint-level synthetic pairs, no images (data.keypoints)",
       PairContent::kKeypoints, true, nullptr, Fixed("pose-auc"), nullptr},
      {"features", "feature pair files written by srpose data --export-features",
       PairContent::kFeatures, false, MakeFeaturePairsDataset, Fixed("pose-auc"), nullptr},
      {"scannet", "ScanNet (LoFTR's indices)", PairContent::kImages, false, MakeScanNetDataset,
       Fixed("pose-auc"), nullptr},
      {"matterport", "Matterport3D (the paper's pairs)", PairContent::kImages, false,
       MakeMatterportDataset, Fixed("matterport"), nullptr},
      {"megadepth", "MegaDepth (LoFTR's indices)", PairContent::kImages, false,
       MakeMegaDepthDataset, Fixed("pose-auc"), nullptr},
      {"ho3d", "HO3D objects", PairContent::kImages, false, MakeHO3DDataset, Fixed("object"),
       nullptr},
      {"linemod", "Linemod objects", PairContent::kImages, false, MakeLinemodDataset,
       Fixed("object"), nullptr},
      {"mapfree", "Niantic map-free relocalisation", PairContent::kImages, false,
       MakeMapFreeDataset, Fixed("mapfree"), nullptr},
      {"colmap", "your own images through a COLMAP model (data.colmap)", PairContent::kImages,
       false, MakeColmapDataset, Fixed("pose-auc"), nullptr},
  };
}

Registry<DatasetSpec>& MutableTable() {
  static Registry<DatasetSpec> table("dataset", BuiltIn());
  return table;
}

}  // namespace

const std::vector<DatasetSpec>& Datasets() { return MutableTable().All(); }
const DatasetSpec* FindDataset(const std::string& name) { return MutableTable().Find(name); }
const DatasetSpec& DatasetNamed(const std::string& name) { return MutableTable().Named(name); }
std::vector<std::string> DatasetNames() { return MutableTable().Names(); }
std::vector<std::string> DatasetChoices() { return DatasetNames(); }

std::string BenchmarkOf(const DataOptions& options) {
  return DatasetNamed(options.name).benchmark(options);
}

std::string ReportNameOf(const DataOptions& options) {
  const DatasetSpec& spec = DatasetNamed(options.name);
  return spec.report_name ? spec.report_name(options) : spec.name;
}

bool DataOptions::HasImages() const { return DatasetNamed(name).content == PairContent::kImages; }

bool RegisterDataset(DatasetSpec spec) {
  SRPOSE_CHECK(spec.benchmark && (spec.make || spec.content == PairContent::kKeypoints),
               "registering dataset '", spec.name, "': the entry needs make and benchmark");
  MutableTable().Add(std::move(spec));
  return true;
}

std::unique_ptr<PairDataset> MakeDataset(const DataOptions& options, const std::string& split) {
  data::CheckSplit(split);
  const DatasetSpec& spec = DatasetNamed(options.name);
  SRPOSE_CHECK(spec.make, "data.name ", spec.name,
               ": its pairs are made by the trainer's feature source, not read as a dataset");
  auto dataset = spec.make(options, split);
  data::CheckNotEmpty(dataset->Size(), options.name + " " + data::Or(options.root, "(no root)"),
                      split);
  return dataset;
}

}  // namespace srpose
