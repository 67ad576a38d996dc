// SRPoseImpl::set_recompute_layers (trainer.recompute_layers): the gradients are those of
// the plain backward, only the layers' inputs stay in the graph, and misuse is refused.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <functional>
#include <map>
#include <set>
#include <string>

#include "model/model_testing.h"
#include "srpose/model/srpose_model.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// A loss that depends on every output entry with distinct weights.
torch::Tensor WeightedSum(const PoseOutput& out) {
  const auto wr = torch::arange(9, out.rotation.options()).view({1, 3, 3}) + 1;
  const auto wt = torch::arange(3, out.translation.options()).view({1, 3}) - 1.5;
  return (out.rotation * wr).sum() + (out.translation * wt).sum();
}

struct Gradients {
  std::map<std::string, torch::Tensor> parameters;
  torch::Tensor descriptors0, descriptors1;
};

// Float64 model and input; descriptors require grad as with a trainable detector.
Gradients Backward(SRPose& model, PoseInput input, bool recompute) {
  model->set_recompute_layers(recompute);
  model->zero_grad();
  input.descriptors0 = input.descriptors0.detach().requires_grad_(true);
  input.descriptors1 = input.descriptors1.detach().requires_grad_(true);
  WeightedSum(model->forward(input)).backward();
  Gradients g;
  for (const auto& p : model->named_parameters()) {
    if (p.value().grad().defined()) g.parameters[p.key()] = p.value().grad().clone();
  }
  g.descriptors0 = input.descriptors0.grad();
  g.descriptors1 = input.descriptors1.grad();
  return g;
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
  const Gradients plain = Backward(model, in, false);
  const Gradients recomputed = Backward(model, in, true);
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

// Nodes reachable from root, counted by name.
std::map<std::string, int> GraphNodes(const torch::Tensor& root) {
  std::map<std::string, int> count;
  std::set<const torch::autograd::Node*> seen;
  std::function<void(const std::shared_ptr<torch::autograd::Node>&)> visit =
      [&](const std::shared_ptr<torch::autograd::Node>& node) {
        if (!node || !seen.insert(node.get()).second) return;
        ++count[node->name()];
        for (const auto& edge : node->next_edges()) visit(edge.function);
      };
  visit(root.grad_fn());
  return count;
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
  const auto plain = GraphNodes(WeightedSum(model->forward(in)));
  model->set_recompute_layers(true);
  const auto recomputed = GraphNodes(WeightedSum(model->forward(in)));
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
  const auto loss = WeightedSum(recomputed);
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
