// MegaDepth loader: scene-info pickles written by Python, converted by our script.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <sstream>

#include "srpose/datasets/common.h"
#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

using testing::ErrorOf;

std::string PyMatrix(const Eigen::MatrixXd& m) {
  std::ostringstream out;
  out.precision(17);
  out << "np.array([";
  for (int r = 0; r < m.rows(); ++r) {
    out << "[";
    for (int c = 0; c < m.cols(); ++c) out << m(r, c) << ",";
    out << "],";
  }
  out << "], dtype=np.float64)";
  return out.str();
}

struct MegaDepthFixture : ::testing::Test {
  std::string dir = testing::TempDir();
  std::string root = dir + "/megadepth";
  std::mt19937_64 rng{testing::TestSeed()};
  Eigen::Matrix4d P[3];  // cam_from_world of images 0, 1, 3
  Eigen::Matrix3d K[3];
  int sizes[3][2] = {{800, 600}, {600, 800}, {1024, 683}};

  void SetUp() override {
    for (int i = 0; i < 3; ++i) {
      P[i] = Eigen::Matrix4d::Identity();
      P[i].topLeftCorner<3, 3>() = testing::RandomRotation(&rng, 0.3);
      P[i].topRightCorner<3, 1>() = testing::RandomVector(&rng, 0.5) + Eigen::Vector3d(0, 0, 4);
      K[i] << 700 + 10 * i, 0, sizes[i][0] / 2.0, 0, 690 + 5 * i, sizes[i][1] / 2.0, 0, 0, 1;
      testing::WriteImage(
          root + "/train/Undistorted_SfM/0015/images/im" + std::to_string(i) + ".jpg", sizes[i][0],
          sizes[i][1]);
    }
    // Image table: 0, 1, None, 3 (index 2 is None as in the released files).
    WritePickle(root + "/index/scene_info_0.1_0.7/0015_0.1_0.3.npz",
                "[(np.array([0, 1]), np.float64(0.25), np.zeros(4)),"
                " (np.array([3, 1]), np.float64(0.05), np.zeros(4)),"
                " (np.array([3, 0]), np.float64(0.0), np.zeros(4))]");
    testing::WriteText(root + "/index/trainvaltest_list/train_list.txt", "0015_0.1_0.3 x\n");
  }

  void WritePickle(const std::string& path, const std::string& pairs) {
    std::ostringstream py;
    py << "import numpy as np, pickle, os\n"
       << "def obj(xs):\n  a = np.empty(len(xs), dtype=object)\n"
       << "  for i, x in enumerate(xs): a[i] = x\n  return a\n"
       << "names = ['Undistorted_SfM/0015/images/im%d.jpg' % i for i in range(3)]\n"
       << "info = {'image_paths': obj([names[0], names[1], None, names[2]]),\n"
       << "  'depth_paths': obj(['d0.h5', 'd1.h5', None, 'd3.h5']),\n"
       << "  'intrinsics': obj([" << PyMatrix(K[0]) << ", " << PyMatrix(K[1]) << ", None, "
       << PyMatrix(K[2]) << "]),\n"
       << "  'poses': obj([" << PyMatrix(P[0]) << ", " << PyMatrix(P[1]) << ", None, "
       << PyMatrix(P[2]) << "]),\n"
       << "  'pair_infos': " << pairs << "}\n"
       << "os.makedirs(os.path.dirname('" << path << "'), exist_ok=True)\n"
       << "with open('" << path << "', 'wb') as f: pickle.dump(info, f, protocol=4)\n";
    ASSERT_EQ(testing::RunPython(dir, py.str()), 0) << testing::ReadLog(dir);
  }

  void Convert(const std::string& folder) {
    const std::string script = testing::SourceDir() + "/scripts/convert_megadepth_index.py";
    std::string out;
    ASSERT_EQ(testing::RunCommand("/usr/bin/python3 " + script + " " + folder, &out), 0) << out;
  }

  DataOptions Options() const {
    DataOptions o;
    o.name = "megadepth";
    o.root = root;
    return o;
  }
};

TEST_F(MegaDepthFixture, UnconvertedPickleIsRefusedWithTheCommand) {
  const std::string error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find("unconverted Python pickle"), std::string::npos) << error;
  EXPECT_NE(error.find("/usr/bin/python3 scripts/convert_megadepth_index.py " + root +
                       "/index/scene_info_0.1_0.7"),
            std::string::npos)
      << error;
}

TEST_F(MegaDepthFixture, ConvertedSceneInfoGivesPosesAndOriginalIntrinsics) {
  Convert(root + "/index/scene_info_0.1_0.7");
  const auto dataset = MakeDataset(Options(), "train");
  // overlap > 0.0 (strict): the pair with overlap 0.0 is dropped.
  ASSERT_EQ(dataset->Size(), 2u);
  EXPECT_EQ(dataset->SamplesPerSubset(), 200);
  const PairSample a = dataset->Get(0), b = dataset->Get(1);
  EXPECT_FALSE(a.metric);
  EXPECT_EQ(a.scene, "0015_0.1_0.3");
  EXPECT_EQ(a.view0.image_path, root + "/train/Undistorted_SfM/0015/images/im0.jpg");
  EXPECT_EQ(a.view1.camera.width, 600);
  EXPECT_EQ(a.view1.camera.height, 800);
  EXPECT_LT((a.view1.camera.K - K[1]).cwiseAbs().maxCoeff(), 1e-12);
  // Pair (3, 1): idx0 > idx1 is kept as given. X_1 = R_1 R_3^T (X_3 - t_3) + t_1.
  EXPECT_EQ(b.view0.image_path, root + "/train/Undistorted_SfM/0015/images/im2.jpg");
  const Eigen::Matrix3d R3 = P[2].topLeftCorner<3, 3>(), R1 = P[1].topLeftCorner<3, 3>();
  const Eigen::Vector3d t3 = P[2].topRightCorner<3, 1>(), t1 = P[1].topRightCorner<3, 1>();
  EXPECT_LT((b.T_0to1.R - R1 * R3.transpose()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((b.T_0to1.t - (t1 - R1 * R3.transpose() * t3)).cwiseAbs().maxCoeff(), 1e-6);
}

// Keypoints found on the 640x480 stretched copy, scaled back by (W/640, H/480), lifted with
// the plane depth and the original K, land on the same plane point in view 1.
TEST_F(MegaDepthFixture, ScaledBackKeypointsAreConsistentWithOriginalK) {
  Convert(root + "/index/scene_info_0.1_0.7");
  const PairSample s = MakeDataset(Options(), "train")->Get(0);
  // A world plane 4 m in front of camera 0, as seen by camera 0: Z_0 = 4.
  int checked = 0;
  for (double y = 30; y < 480; y += 70) {
    for (double x = 25; x < 640; x += 90) {
      const Eigen::Vector3d pixel(x * s.view0.camera.width / 640.0,
                                  y * s.view0.camera.height / 480.0, 1);
      const Eigen::Vector3d X0 = 4.0 * (s.view0.camera.K.inverse() * pixel);
      const Eigen::Vector3d X1 = s.T_0to1.R * X0 + s.T_0to1.t;
      // The same world point through the independent cam_from_world matrices.
      const Eigen::Vector4d Xw = P[0].inverse() * X0.homogeneous();
      const Eigen::Vector3d X1_direct = (P[1] * Xw).head<3>();
      EXPECT_LT((X1 - X1_direct).norm(), 1e-4);
      const Eigen::Vector3d p = K[1] * X1_direct;
      const Eigen::Vector3d q = s.view1.camera.K * X1;
      EXPECT_NEAR(q.x() / q.z(), p.x() / p.z(), 1e-3);
      ++checked;
    }
  }
  EXPECT_GT(checked, 20);
}

TEST_F(MegaDepthFixture, RefusesMalformedJsonAndBadReferences) {
  Convert(root + "/index/scene_info_0.1_0.7");
  const std::string json = root + "/index/scene_info_0.1_0.7/0015_0.1_0.3.json";
  testing::WriteText(json, "{\"image_paths\": [");
  std::string error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find(json), std::string::npos) << error;
  EXPECT_NE(error.find("malformed JSON"), std::string::npos) << error;
  WritePickle(root + "/index/scene_info_0.1_0.7/0015_0.1_0.3.npz",
              "[(np.array([0, 2]), np.float64(0.5), np.zeros(4))]");
  Convert(root + "/index/scene_info_0.1_0.7");
  error = ErrorOf([&] { MakeDataset(Options(), "train"); });
  EXPECT_NE(error.find("without path, intrinsics or pose"), std::string::npos) << error;
}

}  // namespace
}  // namespace srpose
