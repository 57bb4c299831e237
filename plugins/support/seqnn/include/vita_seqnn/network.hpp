// A recurrent sequence classifier: a stack of 1-3 LSTM or GRU layers (optionally
// bidirectional), the last time step's hidden state, a dense layer and a sigmoid giving one
// probability per sequence. The gate equations, gate order, parameter names and shapes are
// PyTorch's (torch.nn.LSTM / torch.nn.GRU), so weights map one to one.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace vita::seqnn {

// One sequence: rows are time steps, columns are features.
using Sequence = Eigen::MatrixXd;

enum class Cell { lstm, gru };

struct Architecture {
  Cell cell = Cell::lstm;
  bool bidirectional = false;
  int inputs = 0;        // features per time step
  int hidden = 64;       // hidden units per direction
  int layers = 1;        // 1 to 3
  double dropout = 0.0;  // between stacked layers and before the head, while training only
};

// "lstm", "gru", "bilstm", "bigru" (the training tool's --model names).
std::string model_name(const Architecture& arch);
// Sets cell and bidirectional from such a name; std::invalid_argument naming it otherwise.
void set_model_name(Architecture& arch, const std::string& name);
// std::invalid_argument saying which field is out of range.
void validate(const Architecture& arch);

// A small deterministic generator (splitmix64), so that a seed gives the same numbers with any
// standard library. Each network and each fit owns its own: there is no global state.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next();
  double uniform();  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  std::size_t below(std::size_t n);  // [0, n)

 private:
  std::uint64_t state_;
};

class Network {
 public:
  // Parameters drawn as PyTorch draws them: every recurrent weight and bias from
  // U(-1/sqrt(hidden), 1/sqrt(hidden)), the head's from U(-1/sqrt(fan_in), 1/sqrt(fan_in)).
  Network(const Architecture& arch, std::uint64_t seed);

  const Architecture& architecture() const { return arch_; }

  // PyTorch's names: weight_ih_l0, weight_hh_l0, bias_ih_l0, bias_hh_l0, the same with
  // _reverse for the backward direction, ..., then head.weight (1 x features) and head.bias.
  // Biases are column vectors (n x 1). Shapes never change after construction.
  const std::vector<std::string>& parameter_names() const { return names_; }
  std::vector<Eigen::MatrixXd>& parameters() { return params_; }
  const std::vector<Eigen::MatrixXd>& parameters() const { return params_; }
  Eigen::Index parameter_count() const;

  // The input features' names (empty until set; the model file requires them) and the
  // normalisation predict and fit apply to every time step: (x - mean) / sd.
  void set_inputs(std::vector<std::string> names);
  const std::vector<std::string>& inputs() const { return inputs_; }
  void set_normalisation(Eigen::RowVectorXd mean, Eigen::RowVectorXd sd);
  const Eigen::RowVectorXd& mean() const { return mean_; }
  const Eigen::RowVectorXd& sd() const { return sd_; }

  // p(label 1) of a raw (unnormalised) sequence, and of many. Thread-safe on a const network.
  double predict(const Sequence& sequence) const;
  Eigen::VectorXd predict(const std::vector<Sequence>& sequences) const;
  // The head's input (the last layer's state after the last step; for a bidirectional layer
  // the forward direction's state after the last step, then the backward direction's after
  // the first, as PyTorch's h_n) and the head's output before the sigmoid.
  Eigen::VectorXd encode(const Sequence& sequence) const;
  double logit(const Sequence& sequence) const;

  // The weighted binary cross-entropy of a batch of sequences of equal length, mean over the
  // batch of weight_i * BCE(p_i, label_i), and its gradient with respect to every parameter
  // (same order and shapes as parameters()). Inputs are normalised here. dropout_seed 0 means
  // no dropout; any other seed draws the dropout masks from it, so the same seed gives the same
  // masks (which is what a finite-difference check needs).
  double loss_and_gradient(const std::vector<const Sequence*>& batch, const std::vector<int>& labels,
                           const std::vector<double>& weights, std::vector<Eigen::MatrixXd>& gradient,
                           std::uint64_t dropout_seed) const;
  // The same loss without the gradient and without dropout.
  double loss(const std::vector<const Sequence*>& batch, const std::vector<int>& labels,
              const std::vector<double>& weights) const;

 private:
  void check_sequence(const Sequence& s) const;
  Architecture arch_;
  std::vector<std::string> names_;
  std::vector<Eigen::MatrixXd> params_;
  std::vector<std::string> inputs_;
  Eigen::RowVectorXd mean_, sd_;
};

// A trained network frozen for inference in single precision (what the live detector runs):
// about twice as fast as Network::predict on the same CPU (twice the SIMD lanes), agreeing
// with it to about 1e-6. A copy: later changes to the network do not reach it.
class Predictor {
 public:
  explicit Predictor(const Network& net);
  const Architecture& architecture() const { return arch_; }
  const std::vector<std::string>& inputs() const { return inputs_; }
  // p(label 1) of a raw sequence, normalised as the network was. Thread-safe.
  double predict(const Sequence& sequence) const;

 private:
  Architecture arch_;
  std::vector<Eigen::MatrixXf> params_;
  std::vector<std::string> inputs_;
  Eigen::RowVectorXd mean_, sd_;
};

}  // namespace vita::seqnn
