#include "srpose/api/pose_picture.h"

#include "srpose/api/public_types.h"
#include "srpose/viz/epipolar.h"

namespace srpose {

cv::Mat DrawPosePicture(const cv::Mat& image0, const cv::Mat& image1, const cv::Matx33d& K0,
                        const cv::Matx33d& K1, const std::optional<Box>& box0,
                        const PoseResult& result) {
  viz::EpipolarScene scene;
  scene.image0 = image0;
  scene.image1 = image1;
  scene.K0 = ToEigen(K0);
  scene.K1 = ToEigen(K1);
  scene.T_0to1 = PoseOf(result);
  scene.keypoints0 = result.keypoints0;
  scene.keypoints1 = result.keypoints1;
  if (box0) {
    scene.box0 = cv::Vec4d(box0->x0, box0->y0, box0->x1, box0->y1);
    scene.used0 = result.used0;
  }
  return viz::DrawEpipolarLines(scene);
}

}  // namespace srpose
