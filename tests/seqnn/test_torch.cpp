// The forward pass, the loss's gradient and one clipped Adam step against PyTorch (Debian's
// python3-torch, run as /usr/bin/python3 tests/seqnn/torch_reference.py) on the same weights.
// Without torch the test fails: it is a test-only dependency that .ci/dev.sh installs.
#include "seqnn_support.hpp"

#include <vita_seqnn/network.hpp>
#include <vita_seqnn/train.hpp>

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <fstream>
#include <string>
#include <vector>

using namespace vita::seqnn;
using nlohmann::json;
using seqnn_test::arch;

namespace {

// Row-major nested lists, as torch.tensor reads them.
json rows(const Eigen::MatrixXd& m) {
  json out = json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    out.push_back(row);
  }
  return out;
}

// A row-major flat list (torch's reshape(-1)) back into a matrix of that shape.
Eigen::MatrixXd from_flat(const json& flat, Eigen::Index r, Eigen::Index c) {
  REQUIRE(flat.size() == static_cast<std::size_t>(r * c));
  Eigen::MatrixXd m(r, c);
  for (Eigen::Index i = 0; i < r; ++i)
    for (Eigen::Index j = 0; j < c; ++j) m(i, j) = flat[static_cast<std::size_t>(i * c + j)].get<double>();
  return m;
}

void compare_with_torch(const std::string& model, int layers) {
  const int inputs = 4, hidden = 5, steps = 7, batch = 4;
  const Architecture a = arch(model, inputs, hidden, layers);
  Network net(a, 21);
  Rng rng(42 + static_cast<std::uint64_t>(layers));
  for (auto& p : net.parameters()) p = seqnn_test::random_matrix(rng, p.rows(), p.cols(), 0.6);
  // A normalisation, so the test also shows that predict applies it (PyTorch gets the
  // normalised sequences).
  const Eigen::RowVectorXd mean = seqnn_test::random_matrix(rng, 1, inputs);
  const Eigen::RowVectorXd sd = (seqnn_test::random_matrix(rng, 1, inputs).array().abs() + 0.5).matrix();
  net.set_normalisation(mean, sd);
  std::vector<Sequence> seqs;
  for (int b = 0; b < batch; ++b) seqs.push_back(seqnn_test::random_matrix(rng, steps, inputs, 2.0));
  const std::vector<int> labels{1, 0, 0, 1};
  const std::vector<double> weights{1.5, 0.5, 2.0, 1.0};
  const double lr = 0.01, clip = 0.5;

  json c;
  c["architecture"] = {{"cell", a.cell == Cell::lstm ? "lstm" : "gru"},
                       {"bidirectional", a.bidirectional},
                       {"inputs", a.inputs},
                       {"hidden", a.hidden},
                       {"layers", a.layers}};
  for (std::size_t k = 0; k < net.parameters().size(); ++k)
    c["parameters"][net.parameter_names()[k]] = rows(net.parameters()[k]);
  c["sequences"] = json::array();
  for (const auto& s : seqs)
    c["sequences"].push_back(rows(((s.rowwise() - mean).array().rowwise() / sd.array()).matrix()));
  c["labels"] = labels;
  c["weights"] = weights;
  c["learning_rate"] = lr;
  c["clip_norm"] = clip;
  // Adam's first step is lr * sign(gradient) whatever the moments; later steps test them.
  const int adam_steps = 3;
  c["adam_steps"] = adam_steps;

  vita::test::TempDir dir;
  dir.write("case.json", c.dump());
  const auto result = vita::test::run_command("/usr/bin/python3 " VITA_SOURCE_DIR "/tests/seqnn/torch_reference.py " +
                                              vita::test::shell_quote((dir / "case.json").string()) + " > " +
                                              vita::test::shell_quote((dir / "torch.json").string()));
  INFO("python3-torch (apt-get install python3-torch) must be installed for this test:\n" << result.out);
  REQUIRE(result.status == 0);
  std::ifstream in(dir / "torch.json");
  const json t = json::parse(in);

  INFO(model << ", " << layers << " layer(s)");
  const int width = hidden * (a.bidirectional ? 2 : 1);
  for (int b = 0; b < batch; ++b) {
    const Eigen::VectorXd features = net.encode(seqs[static_cast<std::size_t>(b)]);
    REQUIRE(features.size() == width);
    for (int j = 0; j < width; ++j) CHECK(features(j) == Approx(t["features"][b][j].get<double>()).margin(1e-5));
    CHECK(net.logit(seqs[static_cast<std::size_t>(b)]) == Approx(t["logits"][b].get<double>()).margin(1e-5));
    CHECK(net.predict(seqs[static_cast<std::size_t>(b)]) == Approx(t["probabilities"][b].get<double>()).margin(1e-5));
  }
  const Eigen::VectorXd batch_p = net.predict(seqs);
  for (int b = 0; b < batch; ++b) CHECK(batch_p(b) == Approx(t["probabilities"][b].get<double>()).margin(1e-5));

  std::vector<Eigen::MatrixXd> grad;
  const auto ptrs = seqnn_test::pointers(seqs);
  CHECK(net.loss_and_gradient(ptrs, labels, weights, grad, 0) == Approx(t["loss"].get<double>()).margin(1e-5));
  Adam adam(net, lr);
  const std::vector<Eigen::MatrixXd> first_gradient = grad;
  for (int step = 0; step < adam_steps; ++step) {
    if (step > 0) net.loss_and_gradient(ptrs, labels, weights, grad, 0);
    clip_gradient_norm(grad, clip);
    adam.step(net, grad);
  }
  grad = first_gradient;
  for (std::size_t k = 0; k < net.parameters().size(); ++k) {
    const std::string& name = net.parameter_names()[k];
    INFO(name);
    const auto& p = net.parameters()[k];
    REQUIRE(t["gradients"].contains(name));
    const Eigen::MatrixXd torch_grad = from_flat(t["gradients"][name], p.rows(), p.cols());
    CHECK((grad[k] - torch_grad).cwiseAbs().maxCoeff() < 1e-5);
    const Eigen::MatrixXd torch_after = from_flat(t["after_step"][name], p.rows(), p.cols());
    CHECK((p - torch_after).cwiseAbs().maxCoeff() < 1e-5);
  }
  // Every parameter of PyTorch's modules has its counterpart here.
  CHECK(t["gradients"].size() == net.parameters().size());
}

}  // namespace

TEST_CASE("seqnn against PyTorch: LSTM of 1 and 2 layers (outputs and gradients and Adam steps)") {
  compare_with_torch("lstm", 1);
  compare_with_torch("lstm", 2);
}

TEST_CASE("seqnn against PyTorch: GRU of 1 and 2 layers (outputs and gradients and Adam steps)") {
  compare_with_torch("gru", 1);
  compare_with_torch("gru", 2);
}

TEST_CASE("seqnn against PyTorch: bidirectional LSTM of 1 and 3 layers (outputs and gradients and Adam steps)") {
  compare_with_torch("bilstm", 1);
  compare_with_torch("bilstm", 3);
}
