// Every parameter's gradient (BPTT through LSTM, GRU and bidirectional stacks, the head and the
// weighted loss) against central finite differences of the loss.
#include "seqnn_support.hpp"

#include <vita_seqnn/network.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

using namespace vita::seqnn;
using seqnn_test::arch;

namespace {

struct Case {
  std::string model;
  int layers;
  double dropout;
};

void check_gradients(const Case& c) {
  const int inputs = 3, hidden = 4, steps = 5, batch = 3;
  Network net(arch(c.model, inputs, hidden, c.layers, c.dropout), 11);
  Rng rng(99);
  // Parameters larger than the initial ones so that the gates leave their linear range.
  for (auto& p : net.parameters()) p = seqnn_test::random_matrix(rng, p.rows(), p.cols(), 0.8);
  net.set_normalisation(Eigen::RowVectorXd::Constant(inputs, 0.3), Eigen::RowVectorXd::Constant(inputs, 1.7));
  std::vector<Sequence> seqs;
  for (int b = 0; b < batch; ++b) seqs.push_back(seqnn_test::random_matrix(rng, steps, inputs, 2.0));
  const auto batch_ptrs = seqnn_test::pointers(seqs);
  const std::vector<int> labels{1, 0, 1};
  const std::vector<double> weights{0.7, 2.5, 1.3};
  const std::uint64_t dropout_seed = c.dropout > 0 ? 1234 : 0;

  std::vector<Eigen::MatrixXd> grad;
  net.loss_and_gradient(batch_ptrs, labels, weights, grad, dropout_seed);
  REQUIRE(grad.size() == net.parameters().size());

  std::vector<Eigen::MatrixXd> dummy;
  auto loss_at = [&]() { return net.loss_and_gradient(batch_ptrs, labels, weights, dummy, dropout_seed); };
  const double h = 1e-5;
  for (std::size_t k = 0; k < net.parameters().size(); ++k) {
    Eigen::MatrixXd& p = net.parameters()[k];
    REQUIRE(grad[k].rows() == p.rows());
    REQUIRE(grad[k].cols() == p.cols());
    Eigen::MatrixXd numeric(p.rows(), p.cols());
    for (Eigen::Index i = 0; i < p.size(); ++i) {
      const double saved = p.data()[i];
      p.data()[i] = saved + h;
      const double up = loss_at();
      p.data()[i] = saved - h;
      const double down = loss_at();
      p.data()[i] = saved;
      numeric.data()[i] = (up - down) / (2 * h);
    }
    const double denom = (grad[k].norm() + numeric.norm());
    INFO(c.model << " layers " << c.layers << " dropout " << c.dropout << ": " << net.parameter_names()[k]
                 << "\nanalytic\n"
                 << grad[k] << "\nnumeric\n"
                 << numeric);
    // Every parameter takes part in the loss, so a zero gradient is a missing path.
    REQUIRE(numeric.norm() > 1e-6);
    CHECK((grad[k] - numeric).norm() / denom < 1e-6);
  }
}

}  // namespace

// Every kind of stack and depth, without dropout and with dropout between layers and before the
// head (its masks fixed by the seed).
TEST_CASE("seqnn gradients: every parameter of each kind of stack against finite differences") {
  const std::string model = GENERATE("lstm", "gru", "bilstm", "bigru");
  const int layers = GENERATE(1, 2, 3);
  const double dropout = GENERATE(0.0, 0.3);
  check_gradients({model, layers, dropout});
}

TEST_CASE("seqnn: dropout changes the training loss and is off at inference") {
  Network net(arch("lstm", 3, 8, 2, 0.5), 5);
  Rng rng(3);
  std::vector<Sequence> seqs{seqnn_test::random_matrix(rng, 6, 3), seqnn_test::random_matrix(rng, 6, 3)};
  const auto ptrs = seqnn_test::pointers(seqs);
  std::vector<Eigen::MatrixXd> g;
  const double plain = net.loss(ptrs, {0, 1}, {1, 1});
  CHECK(net.loss_and_gradient(ptrs, {0, 1}, {1, 1}, g, 0) == plain);
  CHECK(net.loss_and_gradient(ptrs, {0, 1}, {1, 1}, g, 77) != plain);
  CHECK(net.loss_and_gradient(ptrs, {0, 1}, {1, 1}, g, 77) == net.loss_and_gradient(ptrs, {0, 1}, {1, 1}, g, 77));
  // predict never drops: two calls agree, and agree with the loss without dropout.
  CHECK(net.predict(seqs[0]) == net.predict(seqs[0]));
  const double p0 = net.predict(seqs[0]), p1 = net.predict(seqs[1]);
  CHECK(plain == Approx(0.5 * (-std::log(1 - p0) - std::log(p1))).epsilon(1e-12));
}

TEST_CASE("seqnn Predictor: single precision agrees with the network to 1e-5") {
  Rng rng(31);
  for (const std::string model : {"lstm", "gru", "bilstm", "bigru"}) {
    Network net(arch(model, 25, 48, 2), 7);
    net.set_inputs(std::vector<std::string>(25, "x"));
    net.set_normalisation(seqnn_test::random_matrix(rng, 1, 25),
                          (seqnn_test::random_matrix(rng, 1, 25).array().abs() + 0.2).matrix());
    // Weights a trained network might have: larger than the initial ones.
    for (auto& p : net.parameters()) p = seqnn_test::random_matrix(rng, p.rows(), p.cols(), 0.4);
    const Predictor frozen(net);
    CHECK(frozen.inputs() == net.inputs());
    for (int i = 0; i < 10; ++i) {
      const Sequence s = seqnn_test::random_matrix(rng, 10, 25, 3.0);
      INFO(model);
      CHECK(frozen.predict(s) == Approx(net.predict(s)).margin(1e-5));
    }
    CHECK_THROWS_WITH(frozen.predict(Sequence::Zero(10, 24)), Catch::Contains("24 features"));
  }
}
