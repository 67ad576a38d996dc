// Precomputed feature pairs (`data.name: features`, docs/DATA.md "Feature pairs"): one .npz
// per pair under <root>/{train,val,test}/, pairs in file-name order, no images. What
// `srpose data --export-features` writes and `srpose infer --features` reads, plus the
// ground truth:
//   keypoints0, keypoints1      [N_i, 2] float32/64, (x, y) pixels of the original image
//   descriptors0, descriptors1  [N_i, D] float32/64 (the same D in both views)
//   intrinsics0, intrinsics1    [3, 3]   K of the original image
//   image_size0, image_size1    [2]      (width, height) in pixels
//   T_0to1                      [4, 4]   cam1_from_cam0 (X1 = R X0 + t), R a rotation
//   bbox0 (object task)         [4]      (x0, y0, x1, y1) in view-0 pixels
// Every key is checked when the pair is read; a bad file throws naming the file and the key.
#pragma once

#include <memory>
#include <string>

#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "srpose/datasets/pair_features.h"

namespace srpose {

std::unique_ptr<PairDataset> MakeFeaturePairsDataset(const DataOptions& options,
                                                     const std::string& split);

// One pair file: the sample (no image; view.keypoints / view.descriptors set) or an Error
// naming `path` and the key.
PairSample ReadFeaturePair(const std::string& path);

// Writes `pair` as one pair file, atomically (nothing is left half-written).
void WriteFeaturePair(const std::string& path, const PairFeatures& pair);

}  // namespace srpose
