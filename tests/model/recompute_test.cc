// SRPoseImpl::set_recompute_layers (trainer.recompute_layers): the gradients are those of
// the plain backward, only the layers' inputs stay in the graph, and misuse is refused.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <map>
#include <string>

#include "model/model_testing.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

testing::ModelGradients Backward(SRPose& model, const PoseInput& input, bool recompute) {
  model->set_recompute_layers(recompute);
  return testing::Backward(model, input);
}

PoseInput ToDouble(PoseInput in) {
  for (auto* t : {&in.keypoints0, &in.keypoints1, &in.descriptors0, &in.descriptors1,
                  &in.intrinsics0, &in.intrinsics1, &in.bbox0}) {
    if (t->defined()) *t = t->to(torch::kFloat64);
  }
  return in;
}

void ExpectSameGradients(ModelOptions options, const PoseInput& input) {
  SRPose model(options, 16);
  model->to(torch::kFloat64);
  model->train();
  const PoseInput in = ToDouble(input);
  const testing::ModelGradients plain = Backward(model, in, false);
  const testing::ModelGradients recomputed = Backward(model, in, true);
  // Every parameter takes part, except the position encoding when it is ablated.
  const size_t unused = options.position_encoding ? 0 : 2;
  ASSERT_EQ(plain.parameters.size() + unused, model->parameters().size());
  ASSERT_EQ(recomputed.parameters.size(), plain.parameters.size());
  for (const auto& [name, grad] : plain.parameters) {
    const auto& other = recomputed.parameters.at(name);
    EXPECT_GT(grad.abs().max().item<double>(), 0) << name;
    EXPECT_LT(testing::MaxAbsDiff(grad, other), 1e-10 * (1 + grad.abs().max().item<double>()))
        << name;
  }
  EXPECT_LT(testing::MaxAbsDiff(plain.descriptors0, recomputed.descriptors0), 1e-10);
  EXPECT_LT(testing::MaxAbsDiff(plain.descriptors1, recomputed.descriptors1), 1e-10);
}

TEST(RecomputeLayers, SceneGradientsEqualThePlainBackward) {
  ModelOptions o = testing::SmallOptions();
  o.token_position = true;
  PoseInput in = testing::RandomInput(2, 24, 20, 16);
  in.mask1 = torch::ones({2, 20}, torch::kBool);
  in.mask1.narrow(1, 15, 5).select(0, 1).fill_(false);  // pair 1 padded in view 1
  ExpectSameGradients(o, in);
}

TEST(RecomputeLayers, ObjectTaskAndAblationGradientsEqualThePlainBackward) {
  PoseInput in = testing::RandomInput(2, 24, 20, 16);
  in.bbox0 = torch::tensor({{100.0, 80.0, 500.0, 400.0}, {0.0, 0.0, 320.0, 480.0}});
  ExpectSameGradients(testing::SmallOptions("object"), in);
  ModelOptions no_cross = testing::SmallOptions();
  no_cross.cross_attention = false;
  no_cross.position_encoding = false;
  ExpectSameGradients(no_cross, testing::RandomInput(1, 16, 16, 16));
}

int Total(const std::map<std::string, int>& count) {
  int total = 0;
  for (const auto& [name, n] : count) total += n;
  return total;
}

TEST(RecomputeLayers, TheGraphHoldsOneNodePerLayerInsteadOfItsOperations) {
  ModelOptions o = testing::SmallOptions();
  o.n_layers = 3;
  SRPose model(o, 16);
  model->set_attention(AttentionPath::kPlain);  // the graph with its softmaxes
  const PoseInput in = testing::RandomInput(1, 16, 16, 16);
  const auto plain = testing::GraphNodes(testing::WeightedSum(model->forward(in)));
  model->set_recompute_layers(true);
  const auto recomputed = testing::GraphNodes(testing::WeightedSum(model->forward(in)));
  int layer_nodes = 0;
  for (const auto& [name, n] : recomputed) {
    if (name.find("RecomputeBackward") != std::string::npos) layer_nodes += n;
  }
  EXPECT_EQ(layer_nodes, 3);
  // Each layer's softmaxes, products and LayerNorms are gone from the kept graph.
  EXPECT_GT(plain.count("SoftmaxBackward0"), 0u);
  EXPECT_EQ(recomputed.count("SoftmaxBackward0"), 0u);
  EXPECT_LT(Total(recomputed) + 3 * 40, Total(plain))
      << Total(recomputed) << " vs " << Total(plain);
}

TEST(RecomputeLayers, InferenceIsUnchangedAndASecondBackwardIsRefused) {
  SRPose model(testing::SmallOptions(), 16);
  const PoseInput in = testing::RandomInput(1, 16, 12, 16);
  const PoseOutput plain = model->forward(in);
  model->set_recompute_layers(true);
  const PoseOutput recomputed = model->forward(in);
  EXPECT_TRUE(torch::equal(plain.rotation, recomputed.rotation));
  EXPECT_TRUE(torch::equal(plain.translation, recomputed.translation));
  const auto loss = testing::WeightedSum(recomputed);
  loss.backward({}, /*retain_graph=*/true);
  try {
    loss.backward();
    FAIL() << "a second backward through recomputed layers must be refused";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("back-propagated twice"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace srpose
