// The building blocks of policy.dqn: network gradients, Adam, Rprop, the Huber loss, the
// replay buffer and the epsilon schedules.
#include <vita_dqn/agent.hpp>
#include <vita_dqn/network.hpp>

#include <catch2/catch.hpp>

#include <cmath>

using namespace vita::dqn;

TEST_CASE("backward matches finite differences of the network's output", "[policy][network]") {
  Mlp net({4, 7, 5, 3});
  Rng rng(42);
  net.init(rng);
  // Non-zero biases so that every parameter kind is exercised.
  std::normal_distribution<double> n(0.0, 0.3);
  for (std::size_t l = 0; l < net.layers(); ++l)
    for (Eigen::Index i = 0; i < net.bias(l).size(); ++i) net.bias(l)[i] = n(rng);
  Eigen::MatrixXd x(4, 6), c(3, 6);
  for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = n(rng) * 3;
  for (Eigen::Index i = 0; i < c.size(); ++i) c.data()[i] = n(rng);
  // L = sum(c .* f(x)), so dL/df = c.
  auto loss = [&](Mlp& m) { return (c.array() * m.forward(x).array()).sum(); };
  loss(net);
  Eigen::VectorXd grad;
  net.backward(c, grad);
  REQUIRE(grad.size() == net.parameter_count());
  const double h = 1e-6;
  double worst = 0;
  for (Eigen::Index i = 0; i < net.parameter_count(); ++i) {
    const double keep = net.params()[i];
    net.params()[i] = keep + h;
    const double up = loss(net);
    net.params()[i] = keep - h;
    const double down = loss(net);
    net.params()[i] = keep;
    const double numeric = (up - down) / (2 * h);
    worst = std::max(worst, std::abs(numeric - grad[i]) / std::max(1.0, std::abs(numeric)));
  }
  CHECK(worst < 1e-6);
}

TEST_CASE("predict equals forward for one input", "[policy][network]") {
  Mlp net({3, 5, 2});
  Rng rng(1);
  net.init(rng);
  Eigen::VectorXd x(3);
  x << 0.5, -1.0, 2.0;
  const Eigen::VectorXd a = net.predict(x);
  const Eigen::MatrixXd b = net.forward(x);
  CHECK((a - b.col(0)).norm() < 1e-12);
  CHECK_THROWS_AS(net.predict(Eigen::VectorXd::Zero(4)), std::invalid_argument);
}

TEST_CASE("Huber loss is quadratic inside delta and linear outside", "[policy][loss]") {
  CHECK(huber(0.5, 1.0) == Approx(0.125));
  CHECK(huber(-0.5, 1.0) == Approx(0.125));
  CHECK(huber(3.0, 1.0) == Approx(2.5));
  CHECK(huber(-3.0, 2.0) == Approx(4.0));
  CHECK(huber_grad(0.5, 1.0) == Approx(0.5));
  CHECK(huber_grad(3.0, 1.0) == Approx(1.0));
  CHECK(huber_grad(-3.0, 2.0) == Approx(-2.0));
  // Continuous at the threshold.
  CHECK(huber(1.0 + 1e-9, 1.0) == Approx(huber(1.0 - 1e-9, 1.0)));
}

TEST_CASE("Adam's steps follow the bias-corrected moments", "[policy][optimizer]") {
  Adam adam;
  adam.lr = 0.1;
  Eigen::VectorXd p(2), g(2);
  p << 1.0, -2.0;
  g << 4.0, -0.5;
  adam.step(p, g);
  // First step: m_hat = g, v_hat = g^2, so each parameter moves by lr against the sign.
  CHECK(p[0] == Approx(1.0 - 0.1 * 4.0 / (4.0 + 1e-8)));
  CHECK(p[1] == Approx(-2.0 + 0.1 * 0.5 / (0.5 + 1e-8)));
  Eigen::VectorXd g2(2);
  g2 << 2.0, 1.0;
  const Eigen::VectorXd before = p;
  adam.step(p, g2);
  const double m0 = (0.9 * 0.1 * 4.0 + 0.1 * 2.0) / (1 - 0.81);
  const double v0 = (0.999 * 0.001 * 16.0 + 0.001 * 4.0) / (1 - 0.999 * 0.999);
  CHECK(p[0] == Approx(before[0] - 0.1 * m0 / (std::sqrt(v0) + 1e-8)));
  CHECK(adam.t == 2);
}

TEST_CASE("Rprop grows steps while the sign holds and backs off when it flips", "[policy][optimizer]") {
  Rprop rp;
  Eigen::VectorXd p = Eigen::VectorXd::Zero(1), g(1);
  g << 1.0;
  rp.step(p, g);
  CHECK(p[0] == Approx(-0.01));
  rp.step(p, g);
  CHECK(p[0] == Approx(-0.01 - 0.012));
  g << -1.0;
  rp.step(p, g);  // sign change: step size halves, no move this time
  CHECK(p[0] == Approx(-0.022));
  CHECK(rp.delta[0] == Approx(0.006));
}

TEST_CASE("the replay buffer keeps the newest transitions up to its capacity", "[policy][replay]") {
  ReplayBuffer buf(3);
  for (int i = 0; i < 5; ++i) {
    Transition t;
    t.state = Eigen::VectorXd::Constant(2, i);
    t.next_state = t.state;
    t.reward = i;
    buf.push(t);
  }
  REQUIRE(buf.size() == 3);
  CHECK(buf.at(0).reward == 2);
  CHECK(buf.at(1).reward == 3);
  CHECK(buf.at(2).reward == 4);
  CHECK_THROWS(buf.at(3));
  buf.set_capacity(2);
  REQUIRE(buf.size() == 2);
  CHECK(buf.at(0).reward == 3);
  CHECK(buf.at(1).reward == 4);
  CHECK_THROWS_AS(ReplayBuffer(0), std::invalid_argument);
}

TEST_CASE("epsilon schedules: constant, linear to the floor, exponential decay", "[policy][explore]") {
  Exploration e;
  e.epsilon = 0.3;
  e.epsilon_min = 0.05;
  e.decay_decisions = 100;
  CHECK(e.at(0) == Approx(0.3));
  CHECK(e.at(1000) == Approx(0.3));
  e.schedule = EpsilonSchedule::linear;
  CHECK(e.at(50) == Approx(0.175));
  CHECK(e.at(100) == Approx(0.05));
  CHECK(e.at(1000) == Approx(0.05));
  e.schedule = EpsilonSchedule::exponential;
  CHECK(e.at(100) == Approx(0.05 + 0.25 * std::exp(-1.0)));
  CHECK(e.at(100000) == Approx(0.05));
}
