// The Q-network and its optimisers: a fully connected ReLU network whose parameters live in
// one flat vector, so that Adam, Rprop, target copies and soft updates are plain vector
// arithmetic and the model file can store any architecture the same way.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <random>
#include <vector>

namespace vita::dqn {

using Rng = std::mt19937_64;

// Huber loss of an error e with threshold delta, and its derivative.
double huber(double e, double delta);
double huber_grad(double e, double delta);

class Mlp {
 public:
  Mlp() = default;
  // sizes = {inputs, hidden..., outputs}; at least {inputs, outputs}.
  explicit Mlp(std::vector<int> sizes);

  const std::vector<int>& sizes() const { return sizes_; }
  int inputs() const { return sizes_.front(); }
  int outputs() const { return sizes_.back(); }
  std::size_t layers() const { return sizes_.size() - 1; }
  Eigen::Index parameter_count() const { return params_.size(); }

  Eigen::VectorXd& params() { return params_; }
  const Eigen::VectorXd& params() const { return params_; }

  // Views of layer l's weights (outputs x inputs) and biases inside params().
  Eigen::Map<Eigen::MatrixXd> weights(std::size_t l);
  Eigen::Map<const Eigen::MatrixXd> weights(std::size_t l) const;
  Eigen::Map<Eigen::VectorXd> bias(std::size_t l);
  Eigen::Map<const Eigen::VectorXd> bias(std::size_t l) const;

  // He-uniform weights, zero biases: keeps ReLU activations at a steady scale.
  void init(Rng& rng);

  // Outputs for a batch of inputs (one column each). Keeps the activations for backward();
  // buffers are reused while the batch size stays the same.
  const Eigen::MatrixXd& forward(const Eigen::Ref<const Eigen::MatrixXd>& x);
  // Gradient of the loss with respect to params(), given d loss / d output of the last
  // forward() (same shape as its result). Overwrites grad.
  void backward(const Eigen::Ref<const Eigen::MatrixXd>& d_out, Eigen::VectorXd& grad);

  // One input, no cached state (safe on a const network).
  Eigen::VectorXd predict(const Eigen::Ref<const Eigen::VectorXd>& x) const;

 private:
  std::vector<int> sizes_;
  std::vector<Eigen::Index> w_offset_, b_offset_;
  Eigen::VectorXd params_;
  std::vector<Eigen::MatrixXd> acts_;    // acts_[0] = input, acts_[l] = output of layer l
  std::vector<Eigen::MatrixXd> deltas_;  // d loss / d output of each layer, reused
};

struct Adam {
  double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8;
  std::int64_t t = 0;
  Eigen::VectorXd m, v;

  void reset(Eigen::Index n);
  void step(Eigen::VectorXd& params, const Eigen::VectorXd& grad);
};

// iRprop- (Igel & Huesken 2000): per-parameter step sizes driven by the gradient's sign, the
// full-batch optimiser Riedmiller used for NFQ. Its state is per fit, so it is not saved.
struct Rprop {
  double eta_plus = 1.2, eta_minus = 0.5, delta_init = 0.01, delta_min = 1e-6, delta_max = 1.0;
  Eigen::VectorXd delta, prev_grad;

  void reset(Eigen::Index n);
  void step(Eigen::VectorXd& params, const Eigen::VectorXd& grad);
};

}  // namespace vita::dqn
