// PoseEstimator: same pose as `srpose infer --features`, thread safety, the resize rule
// seen from the model, and every refusal / invalid outcome of bad input.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "srpose/api/serving.h"
#include "srpose/core/npz.h"
#include "srpose/features/detector.h"
#include "srpose/model/checkpoint.h"
#include "srpose/srpose.h"
#include "testing/testing.h"

namespace srpose {
namespace {

const cv::Matx33d kK = MakeK(300, 310, 160, 120);  // for the 320 x 240 fixture image

class Estimator : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::TempDir());
    std::string out;
    ASSERT_EQ(testing::ConvertParityCheckpoint(SceneCheckpoint(), &out), 0) << out;
    // The same weights as an object-task checkpoint (the task only changes the prompt).
    Checkpoint ck = LoadCheckpoint(SceneCheckpoint());
    ck.model.task = "object";
    SaveCheckpoint(ck, ObjectCheckpoint());
    scene_ = new PoseEstimator(SceneCheckpoint(), Options());
  }
  static void TearDownTestSuite() { delete scene_; }

  // Detection at 320x240, the fixture's own size, keeps the tests fast on two cores.
  static DetectorOptions Options() {
    DetectorOptions o;
    o.max_keypoints = 256;
    o.resize = "320x240";
    return o;
  }
  static std::string SceneCheckpoint() { return *dir_ + "/scene.ckpt"; }
  static std::string ObjectCheckpoint() { return *dir_ + "/object.ckpt"; }
  static cv::Mat Image0() { return ReadImage(testing::DataPath("superpoint_small_input.png")); }
  // Image 0 rotated by 4 degrees and shifted: a plausible second view.
  static cv::Mat Image1() {
    cv::Mat out;
    const cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(170, 115), 4.0, 1.0);
    cv::warpAffine(Image0(), out, M, Image0().size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    return out;
  }
  static std::string ErrorOf(const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.what();
    }
    return "(no error)";
  }
  static std::string* dir_;
  static PoseEstimator* scene_;
};
std::string* Estimator::dir_ = nullptr;
PoseEstimator* Estimator::scene_ = nullptr;

double PoseDiff(const PoseResult& a, const PoseResult& b) {
  return std::max(cv::norm(a.R_0to1 - b.R_0to1, cv::NORM_INF),
                  cv::norm(a.t_0to1 - b.t_0to1, cv::NORM_INF));
}

ViewFeatures View(const NpzArrays& z, const std::string& suffix) {
  const auto kp = ToTensor(z.at("keypoints" + suffix), "kp")[0].to(torch::kFloat32).contiguous();
  const auto d = ToTensor(z.at("descriptors" + suffix), "d")[0].to(torch::kFloat32).contiguous();
  ViewFeatures v;
  for (int64_t i = 0; i < kp.size(0); ++i)
    v.keypoints.emplace_back(kp[i][0].item<float>(), kp[i][1].item<float>());
  v.descriptors = cv::Mat(d.size(0), d.size(1), CV_32F, d.data_ptr<float>()).clone();
  return v;
}

cv::Matx33d KOf(const NpzArrays& z, const std::string& key) {
  const auto K = ToTensor(z.at(key), key)[0].to(torch::kFloat64).contiguous();
  cv::Matx33d out;
  std::copy_n(K.data_ptr<double>(), 9, out.val);
  return out;
}

TEST_F(Estimator, GivesTheSamePoseAsInferFeatures) {
  const std::string npz = testing::DataPath("parity_small_io.npz");
  std::string out;
  ASSERT_EQ(
      testing::RunCommand(testing::SrposeBinary() + " infer --checkpoint " + SceneCheckpoint() +
                              " --features " + npz + " --json --threads 2",
                          &out),
      0)
      << out;
  const auto json = nlohmann::json::parse(out.substr(out.find('{')));
  const NpzArrays z = ReadNpz(npz);
  const PoseResult r = scene_->EstimateFromFeatures(View(z, "0"), KOf(z, "intrinsics0"),
                                                    View(z, "1"), KOf(z, "intrinsics1"));
  ASSERT_TRUE(r.valid) << r.reason;
  EXPECT_EQ(r.num_keypoints0, 300);
  EXPECT_EQ(r.num_keypoints1, 260);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      EXPECT_NEAR(r.R_0to1(i, j), json["poses"][0]["rotation"][i][j].get<double>(), 1e-6);
    }
    EXPECT_NEAR(r.t_0to1[i], json["poses"][0]["translation"][i].get<double>(), 1e-6);
  }
  // And the released code's pose (the fixture), as the CLI parity test checks.
  const auto R = ToTensor(z.at("rotation"), "rotation").to(torch::kFloat64);
  EXPECT_NEAR(r.R_0to1(0, 0), R[0][0][0].item<double>(), 1e-4);
}

TEST_F(Estimator, ConcurrentCallsGiveTheSequentialResult) {
  const cv::Mat a = Image0(), b = Image1();
  const PoseResult want = scene_->Estimate(a, kK, b, kK);
  ASSERT_TRUE(want.valid) << want.reason;
  std::vector<PoseResult> got(4);
  std::thread t1([&] {
    got[0] = scene_->Estimate(a, kK, b, kK);
    got[1] = scene_->Estimate(b, kK, a, kK);
  });
  std::thread t2([&] {
    got[2] = scene_->Estimate(a, kK, b, kK);
    got[3] = scene_->Estimate(b, kK, a, kK);
  });
  t1.join();
  t2.join();
  const PoseResult reverse = scene_->Estimate(b, kK, a, kK);
  for (int i = 0; i < 4; ++i) {
    EXPECT_TRUE(got[i].valid);
    EXPECT_LT(PoseDiff(got[i], i % 2 ? reverse : want), 1e-6) << i;
  }
  std::printf(
      "timing: Estimate on a 320x240 pair, 256 keypoints: detect %.1f ms, regress %.1f ms\n",
      want.detect_ms, want.regress_ms);
}

// Image 0 turned the other way: a third view that pairs with both.
cv::Mat Image2(const cv::Mat& image0) {
  cv::Mat out;
  const cv::Mat M = cv::getRotationMatrix2D(cv::Point2f(150, 130), -3.0, 1.0);
  cv::warpAffine(image0, out, M, image0.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return out;
}

PairRequest Request(const std::string& a, const std::string& b) {
  PairRequest r;
  r.image0 = a, r.image1 = b, r.K0 = kK, r.K1 = kK;
  return r;
}

TEST_F(Estimator, BatchEqualsEstimateAndReadsAndDetectsASharedImageOnce) {
  const std::string a = *dir_ + "/a.png", b = *dir_ + "/b.png", c = *dir_ + "/c.png";
  cv::imwrite(a, Image0());
  cv::imwrite(b, Image1());
  cv::imwrite(c, Image2(Image0()));
  const std::vector<PairRequest> pairs = {Request(a, b), Request(a, c), Request(b, c),
                                          Request(c, a)};
  std::vector<size_t> order;
  const std::vector<PoseResult> got =
      scene_->EstimateBatch(pairs, {}, [&](size_t i, const PoseResult& r) {
        order.push_back(i);
        EXPECT_TRUE(r.valid);
      });
  ASSERT_EQ(got.size(), 4u);
  EXPECT_EQ(order, (std::vector<size_t>{0, 1, 2, 3}));
  // Bitwise: a detection on the lookahead thread overlaps the regression, which leaves
  // OpenBLAS's process-wide thread count alone, so the overlap changes no product.
  for (size_t i = 0; i < pairs.size(); ++i) {
    const PoseResult one =
        scene_->Estimate(ReadImage(pairs[i].image0), kK, ReadImage(pairs[i].image1), kK);
    ASSERT_TRUE(got[i].valid) << got[i].reason;
    EXPECT_EQ(PoseDiff(got[i], one), 0.0) << i;
    EXPECT_EQ(got[i].keypoints0, one.keypoints0) << i;
  }
  // a and b are read and detected for pair 0, c for pair 1; pairs 2 and 3 cost nothing.
  EXPECT_GT(got[0].detect_ms, 0);
  EXPECT_GT(got[1].detect_ms, 0);
  EXPECT_GT(got[0].decode_ms, 0);
  EXPECT_EQ(got[2].detect_ms, 0);
  EXPECT_EQ(got[3].detect_ms, 0);
  EXPECT_EQ(got[3].decode_ms, 0);
  for (int lookahead : {0, 3}) {
    BatchOptions o;
    o.lookahead = lookahead;
    const std::vector<PoseResult> again = scene_->EstimateBatch(pairs, o);
    for (size_t i = 0; i < pairs.size(); ++i) {
      EXPECT_EQ(PoseDiff(again[i], got[i]), 0.0) << "lookahead " << lookahead << " pair " << i;
    }
  }
  std::printf(
      "timing: 4 pairs of 3 images, 256 keypoints: detect %.1f + %.1f ms, regress %.1f ms\n",
      got[0].detect_ms, got[1].detect_ms, got[0].regress_ms);
}

TEST_F(Estimator, BatchSkipsOrRefusesABadPairByItsName) {
  const std::string a = *dir_ + "/a.png";
  cv::imwrite(a, Image0());
  std::vector<PairRequest> pairs = {Request(a, a), Request(a, *dir_ + "/missing.png"),
                                    Request(a, a)};
  for (size_t i = 0; i < pairs.size(); ++i) pairs[i].name = "pairs.jsonl:" + std::to_string(i + 1);
  BatchOptions skip;
  skip.skip_bad = true;
  const std::vector<PoseResult> got = scene_->EstimateBatch(pairs, skip);
  EXPECT_TRUE(got[0].valid && got[2].valid);
  EXPECT_FALSE(got[1].valid);
  EXPECT_TRUE(got[1].refused);
  EXPECT_EQ(got[1].reason, "pairs.jsonl:2: " + *dir_ + "/missing.png: no such image file");
  EXPECT_EQ(PoseDiff(got[0], got[2]), 0.0);

  std::vector<size_t> seen;
  const auto record = [&](size_t i, const PoseResult&) { seen.push_back(i); };
  EXPECT_EQ(ErrorOf([&] { scene_->EstimateBatch(pairs, {}, record); }), got[1].reason);
  EXPECT_EQ(seen, std::vector<size_t>{0});  // the pair before it was done, none after
  // A bad K is refused before any image is read.
  seen.clear();
  pairs[2].K1 = MakeK(300, std::nan(""), 160, 120);
  EXPECT_EQ(ErrorOf([&] {
              scene_->EstimateBatch(pairs, {}, record);
            }).rfind("pairs.jsonl:3: K1 contains NaN or infinite values", 0),
            0u);
  EXPECT_TRUE(seen.empty());
  BatchOptions negative;
  negative.lookahead = -1;
  EXPECT_NE(ErrorOf([&] { scene_->EstimateBatch(pairs, negative); }).find("lookahead"),
            std::string::npos);
}

TEST_F(Estimator, BatchAttentionRowsAreDistributionsOverView1) {
  PairRequest r;
  r.pixels0 = Image0(), r.pixels1 = Image1(), r.K0 = kK, r.K1 = kK;
  BatchOptions o;
  o.attention = true;
  const PoseResult p = scene_->EstimateBatch({r}, o).front();
  ASSERT_TRUE(p.valid) << p.reason;
  EXPECT_EQ(PoseDiff(p, scene_->Estimate(r.pixels0, kK, r.pixels1, kK)), 0.0);
  ASSERT_EQ(p.attention01.rows, p.num_used0);
  ASSERT_EQ(p.attention01.cols, p.num_keypoints1);
  cv::Mat sums;
  cv::reduce(p.attention01, sums, 1, cv::REDUCE_SUM);
  double lo = 0, hi = 0;
  cv::minMaxLoc(sums, &lo, &hi);
  EXPECT_NEAR(lo, 1.0, 1e-4);
  EXPECT_NEAR(hi, 1.0, 1e-4);
  EXPECT_TRUE(scene_->Estimate(r.pixels0, kK, r.pixels1, kK).attention01.empty());
}

TEST_F(Estimator, TheModelSeesOriginalPixelsWithTheOriginalK) {
  // The resize (320x240 here) stretches a 160x120 image 2x. Feeding the 320x240 copy
  // itself, with K scaled by 2, must give the same detections (x2) and the same pose: the
  // model works on K^-1 [x, y, 1] of the original frame, whatever the detection frame.
  cv::Mat a, b, a2, b2;
  cv::resize(Image0(), a, cv::Size(160, 120), 0, 0, cv::INTER_AREA);
  cv::resize(Image1(), b, cv::Size(160, 120), 0, 0, cv::INTER_AREA);
  cv::resize(a, a2, cv::Size(320, 240), 0, 0, cv::INTER_LINEAR);
  cv::resize(b, b2, cv::Size(320, 240), 0, 0, cv::INTER_LINEAR);
  const cv::Matx33d K = MakeK(kK(0, 0) / 2, kK(1, 1) / 2, kK(0, 2) / 2, kK(1, 2) / 2);
  const cv::Matx33d K2 = kK;
  const PoseResult small = scene_->Estimate(a, K, b, K);
  const PoseResult big = scene_->Estimate(a2, K2, b2, K2);
  ASSERT_TRUE(small.valid && big.valid);
  ASSERT_EQ(small.keypoints0.size(), big.keypoints0.size());
  for (size_t i = 0; i < small.keypoints0.size(); ++i) {
    EXPECT_EQ(small.keypoints0[i] * 2, big.keypoints0[i]);
  }
  EXPECT_LT(PoseDiff(small, big), 1e-4);
  // With an unscaled K the normalised coordinates change, and so does the pose.
  EXPECT_GT(PoseDiff(small, scene_->Estimate(a2, K, b2, K)), 1e-4);
}

TEST_F(Estimator, AFlatImageGivesAnInvalidPoseWithAReason) {
  const cv::Mat flat(240, 320, CV_8UC1, cv::Scalar(127));
  const PoseResult r = scene_->Estimate(flat, kK, Image0(), kK);
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.reason, "no keypoints in image 0 (flat or textureless?)");
  EXPECT_EQ(r.num_keypoints0, 0);
  EXPECT_GT(r.num_keypoints1, 0);
  EXPECT_TRUE(cv::checkRange(r.R_0to1) && cv::checkRange(r.t_0to1));
  EXPECT_FALSE(scene_->Estimate(Image0(), kK, flat, kK).valid);
}

TEST_F(Estimator, RefusesTinyEmptyImagesAndBadIntrinsics) {
  const cv::Mat a = Image0();
  EXPECT_NE(ErrorOf([&] {
              scene_->Estimate(cv::Mat(5, 5, CV_8UC1, cv::Scalar(3)), kK, a, kK);
            }).find("image 0: image is 5x5; the detectors need at least 8x8 pixels"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { scene_->Estimate(a, kK, cv::Mat(), kK); }).find("image 1: empty image"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf([&] { scene_->Estimate(a, MakeK(0, 300, 160, 120), a, kK); }).find("K0 is singular"),
      std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              scene_->Estimate(a, kK, a, MakeK(300, 300, NAN, 120));
            }).find("K1 contains NaN"),
            std::string::npos);
  cv::Matx33d bad_row = kK;
  bad_row(2, 2) = 2;
  EXPECT_NE(ErrorOf([&] { scene_->Estimate(a, bad_row, a, kK); }).find("K0: last row"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              scene_->Estimate(a, kK, a, kK, Box{0, 0, 10, 10});
            }).find("box0 given to a scene-task checkpoint"),
            std::string::npos);
}

TEST_F(Estimator, ObjectTaskChecksTheBoxAndReportsTheKeptKeypoints) {
  const PoseEstimator object(ObjectCheckpoint(), Options());
  const cv::Mat a = Image0(), b = Image1();
  EXPECT_NE(ErrorOf([&] { object.Estimate(a, kK, b, kK); }).find("needs box0"), std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              object.Estimate(a, kK, b, kK, Box{200, 10, 100, 50});
            }).find("inverted"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              object.Estimate(a, kK, b, kK, Box{400, 300, 500, 400});
            }).find("lies outside image 0 (320x240)"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] {
              object.Estimate(a, kK, b, kK, Box{NAN, 0, 5, 5});
            }).find("NaN"),
            std::string::npos);
  // Keypoints sit on integer pixels (detected on the image as it is): this box holds none.
  const PoseResult empty = object.Estimate(a, kK, b, kK, Box{100.1, 100.1, 100.4, 100.4});
  EXPECT_FALSE(empty.valid);
  EXPECT_EQ(empty.reason, "no keypoint of image 0 lies inside box0");

  const Box left{0.5, 0.5, 160, 239};
  const PoseResult r = object.Estimate(a, kK, b, kK, left);
  ASSERT_TRUE(r.valid) << r.reason;
  int inside = 0;
  for (size_t i = 1; i < r.keypoints0.size(); ++i) {  // index 0 is zeroed (released quirk)
    const auto& p = r.keypoints0[i];
    inside += p.x >= left.x0 && p.x <= left.x1 && p.y >= left.y0 && p.y <= left.y1;
  }
  EXPECT_EQ(r.num_used0, inside);
  EXPECT_LT(r.num_used0, r.num_keypoints0);
  for (int i : r.used0) EXPECT_LE(r.keypoints0[i].x, left.x1);
}

TEST_F(Estimator, RefusesADetectorThatDoesNotMatchTheCheckpoint) {
  DetectorOptions sift = Options();
  sift.name = "sift";
  EXPECT_NE(ErrorOf([&] {
              PoseEstimator(SceneCheckpoint(), sift);
            }).find("trained on superpoint features, but the detector is sift"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { PoseEstimator(*dir_ + "/missing.ckpt"); }).find("missing.ckpt"),
            std::string::npos);
}

// A model trained on keypoint-level synthetic pairs has no detector of its own: the one
// rule (CheckDetectorServesCheckpoint, shared with `srpose eval`) lets any detector of its
// descriptor width serve it, and refuses others by width.
TEST_F(Estimator, AKeypointLevelModelIsServedByAnyDetectorOfItsWidth) {
  Checkpoint ck = LoadCheckpoint(SceneCheckpoint());
  ck.features = kKeypointLevelFeatures;
  ck.extractor_state.clear();  // no detector was trained with it
  const std::string path = *dir_ + "/keypoint_level.ckpt";
  SaveCheckpoint(ck, path);
  DetectorOptions superpoint = Options();
  superpoint.weights = SceneCheckpoint();
  const PoseEstimator keypoint_level(path, superpoint);
  const PoseResult a = keypoint_level.Estimate(Image0(), kK, Image1(), kK);
  const PoseResult b = scene_->Estimate(Image0(), kK, Image1(), kK);
  ASSERT_TRUE(a.valid) << a.reason;
  EXPECT_LT(PoseDiff(a, b), 1e-6) << "same weights, same detector: same pose";
  DetectorOptions sift = Options();
  sift.name = "sift";
  EXPECT_NE(ErrorOf([&] {
              PoseEstimator(path, sift);
            }).find("keypoint_level.ckpt: expects 256-d descriptors, the sift detector gives 128"),
            std::string::npos);
}

TEST_F(Estimator, FeaturesOfTheWrongWidthAreRefused) {
  ViewFeatures v;
  v.keypoints = {{1, 2}, {3, 4}};
  v.descriptors = cv::Mat::ones(2, 128, CV_32F);
  EXPECT_NE(ErrorOf([&] {
              scene_->EstimateFromFeatures(v, kK, v, kK);
            }).find("view 0: descriptors must be 2 x 256 CV_32F"),
            std::string::npos);
}

// DetectorOverrides change one option of the recorded detector (SuperPoint here; the
// RootSIFT case is in tests/cli/serving_test.cc), checked as a config key.
TEST_F(Estimator, OverridesChangeOneOptionOfTheRecordedDetector) {
  const PoseEstimator est(SceneCheckpoint(),
                          DetectorOverrides().max_keypoints(64).resize("320x240").threshold(0.001));
  const DetectorOptions recorded = RecordedDetector(LoadCheckpoint(SceneCheckpoint()), "scene");
  EXPECT_EQ(est.detector_options().name, recorded.name);
  EXPECT_EQ(est.detector_options().nms_radius, recorded.nms_radius);
  EXPECT_EQ(est.detector_options().max_keypoints, 64);
  EXPECT_EQ(est.detector_options().resize, "320x240");
  EXPECT_DOUBLE_EQ(est.detector_options().threshold, 0.001);
  const PoseResult r = est.Estimate(Image0(), kK, Image1(), kK);
  EXPECT_TRUE(r.valid) << r.reason;
  EXPECT_LE(r.num_keypoints0, 64);
  EXPECT_NE(ErrorOf([] {
              PoseEstimator(SceneCheckpoint(), DetectorOverrides().max_keypoints(0));
            }).find("detector.max_keypoints"),
            std::string::npos);
  EXPECT_NE(ErrorOf([] {
              PoseEstimator(SceneCheckpoint(), DetectorOverrides().Set("nope", "1"));
            }).find("detector.nope"),
            std::string::npos);
  // The example program serves the checkpoint the same way.
  std::string out;
  ASSERT_EQ(testing::RunCommand(testing::BuildDir() + "/estimate_pose " + SceneCheckpoint() + " " +
                                    testing::DataPath("superpoint_small_input.png") + " " +
                                    testing::DataPath("superpoint_small_input.png") +
                                    " 300 310 160 120 40",
                                &out),
            0)
      << out;
  EXPECT_NE(out.find("keypoints 40 / 40"), std::string::npos) << out;
}

}  // namespace
}  // namespace srpose
