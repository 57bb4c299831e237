#include <vita_dqn/network.hpp>

#include <cmath>
#include <stdexcept>
#include <string>

namespace vita::dqn {

double huber(double e, double delta) {
  const double a = std::abs(e);
  return a <= delta ? 0.5 * e * e : delta * (a - 0.5 * delta);
}

double huber_grad(double e, double delta) {
  if (e > delta) return delta;
  if (e < -delta) return -delta;
  return e;
}

Mlp::Mlp(std::vector<int> sizes) : sizes_(std::move(sizes)) {
  if (sizes_.size() < 2) throw std::invalid_argument("a network needs at least an input and an output layer");
  Eigen::Index n = 0;
  for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
    if (sizes_[l] < 1 || sizes_[l + 1] < 1) throw std::invalid_argument("layer sizes must be positive");
    w_offset_.push_back(n);
    n += static_cast<Eigen::Index>(sizes_[l + 1]) * sizes_[l];
    b_offset_.push_back(n);
    n += sizes_[l + 1];
  }
  params_ = Eigen::VectorXd::Zero(n);
  acts_.resize(sizes_.size());
}

Eigen::Map<Eigen::MatrixXd> Mlp::weights(std::size_t l) {
  return {params_.data() + w_offset_[l], sizes_[l + 1], sizes_[l]};
}
Eigen::Map<const Eigen::MatrixXd> Mlp::weights(std::size_t l) const {
  return {params_.data() + w_offset_[l], sizes_[l + 1], sizes_[l]};
}
Eigen::Map<Eigen::VectorXd> Mlp::bias(std::size_t l) { return {params_.data() + b_offset_[l], sizes_[l + 1]}; }
Eigen::Map<const Eigen::VectorXd> Mlp::bias(std::size_t l) const {
  return {params_.data() + b_offset_[l], sizes_[l + 1]};
}

void Mlp::init(Rng& rng) {
  for (std::size_t l = 0; l < layers(); ++l) {
    const double limit = std::sqrt(6.0 / sizes_[l]);
    std::uniform_real_distribution<double> u(-limit, limit);
    auto w = weights(l);
    for (Eigen::Index j = 0; j < w.cols(); ++j)
      for (Eigen::Index i = 0; i < w.rows(); ++i) w(i, j) = u(rng);
    bias(l).setZero();
  }
}

const Eigen::MatrixXd& Mlp::forward(const Eigen::Ref<const Eigen::MatrixXd>& x) {
  if (x.rows() != inputs())
    throw std::invalid_argument("network input has " + std::to_string(x.rows()) + " values, expected " +
                                std::to_string(inputs()));
  acts_[0] = x;
  for (std::size_t l = 0; l < layers(); ++l) {
    auto& out = acts_[l + 1];
    out.resize(sizes_[l + 1], x.cols());
    out.noalias() = weights(l) * acts_[l];
    out.colwise() += bias(l);
    if (l + 1 < layers()) out = out.cwiseMax(0.0);
  }
  return acts_.back();
}

void Mlp::backward(const Eigen::Ref<const Eigen::MatrixXd>& d_out, Eigen::VectorXd& grad) {
  grad.resize(params_.size());
  // One buffer per layer: their shapes differ, so sharing one would reallocate every step.
  deltas_.resize(sizes_.size());
  deltas_.back() = d_out;
  for (std::size_t l = layers(); l-- > 0;) {
    const Eigen::MatrixXd& delta = deltas_[l + 1];
    Eigen::Map<Eigen::MatrixXd> gw(grad.data() + w_offset_[l], sizes_[l + 1], sizes_[l]);
    Eigen::Map<Eigen::VectorXd> gb(grad.data() + b_offset_[l], sizes_[l + 1]);
    gw.noalias() = delta * acts_[l].transpose();
    gb = delta.rowwise().sum();
    if (l == 0) break;
    Eigen::MatrixXd& below = deltas_[l];
    below.resize(sizes_[l], delta.cols());
    below.noalias() = weights(l).transpose() * delta;
    // ReLU passes the gradient only where its output was positive.
    below = (acts_[l].array() > 0.0).select(below, 0.0);
  }
}

Eigen::VectorXd Mlp::predict(const Eigen::Ref<const Eigen::VectorXd>& x) const {
  if (x.size() != inputs())
    throw std::invalid_argument("network input has " + std::to_string(x.size()) + " values, expected " +
                                std::to_string(inputs()));
  Eigen::VectorXd a = x;
  for (std::size_t l = 0; l < layers(); ++l) {
    Eigen::VectorXd z = weights(l) * a + bias(l);
    a = l + 1 < layers() ? Eigen::VectorXd(z.cwiseMax(0.0)) : z;
  }
  return a;
}

void Adam::reset(Eigen::Index n) {
  t = 0;
  m = Eigen::VectorXd::Zero(n);
  v = Eigen::VectorXd::Zero(n);
}

void Adam::step(Eigen::VectorXd& params, const Eigen::VectorXd& grad) {
  if (m.size() != params.size()) reset(params.size());
  ++t;
  m = beta1 * m + (1.0 - beta1) * grad;
  v = beta2 * v + (1.0 - beta2) * grad.cwiseAbs2();
  const double c1 = 1.0 - std::pow(beta1, static_cast<double>(t));
  const double c2 = 1.0 - std::pow(beta2, static_cast<double>(t));
  params.array() -= lr * (m.array() / c1) / ((v.array() / c2).sqrt() + eps);
}

void Rprop::reset(Eigen::Index n) {
  delta = Eigen::VectorXd::Constant(n, delta_init);
  prev_grad = Eigen::VectorXd::Zero(n);
}

void Rprop::step(Eigen::VectorXd& params, const Eigen::VectorXd& grad) {
  if (delta.size() != params.size()) reset(params.size());
  for (Eigen::Index i = 0; i < params.size(); ++i) {
    double g = grad[i];
    const double s = g * prev_grad[i];
    if (s > 0) {
      delta[i] = std::min(delta[i] * eta_plus, delta_max);
    } else if (s < 0) {
      delta[i] = std::max(delta[i] * eta_minus, delta_min);
      g = 0;  // iRprop-: after a sign change skip this step and forget the gradient
    }
    if (g > 0) params[i] -= delta[i];
    else if (g < 0) params[i] += delta[i];
    prev_grad[i] = g;
  }
}

}  // namespace vita::dqn
