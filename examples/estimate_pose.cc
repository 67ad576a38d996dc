// estimate_pose: the relative pose of two images through the public API only.
//
//   build/estimate_pose CHECKPOINT IMAGE0 IMAGE1 fx fy cx cy [MAX_KEYPOINTS]
//
// Both images share the intrinsics given (pixels of the original images). The detector is
// the one the checkpoint records (SuperPoint, RootSIFT, ...), with MAX_KEYPOINTS changed
// when given.
#include <cstdio>
#include <cstdlib>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "srpose/srpose.h"

int main(int argc, char** argv) {
  if (argc != 8 && argc != 9) {
    std::fprintf(stderr, "usage: %s CHECKPOINT IMAGE0 IMAGE1 fx fy cx cy [MAX_KEYPOINTS]\n",
                 argv[0]);
    return 2;
  }
  try {
    srpose::DetectorOverrides detector;  // what the checkpoint records, unless changed here
    if (argc == 9) detector.max_keypoints(std::atoi(argv[8]));
    const srpose::PoseEstimator estimator(argv[1], detector);
    const cv::Mat image0 = cv::imread(argv[2], cv::IMREAD_UNCHANGED);
    const cv::Mat image1 = cv::imread(argv[3], cv::IMREAD_UNCHANGED);
    const cv::Matx33d K = srpose::MakeK(std::stod(argv[4]), std::stod(argv[5]), std::stod(argv[6]),
                                        std::stod(argv[7]));
    const srpose::PoseResult r = estimator.Estimate(image0, K, image1, K);
    if (!r.valid) {
      std::fprintf(stderr, "no pose: %s\n", r.reason.c_str());
      return 1;
    }
    for (int i = 0; i < 3; ++i) {
      std::printf("R_0to1 row %d: %9.6f %9.6f %9.6f   t_0to1[%d] = %9.6f\n", i, r.R_0to1(i, 0),
                  r.R_0to1(i, 1), r.R_0to1(i, 2), i, r.t_0to1[i]);
    }
    std::printf("keypoints %d / %d, detect %.1f ms, regress %.1f ms\n", r.num_keypoints0,
                r.num_keypoints1, r.detect_ms, r.regress_ms);
  } catch (const std::exception& e) {  // bad input ends here (srpose::Error), one line
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
