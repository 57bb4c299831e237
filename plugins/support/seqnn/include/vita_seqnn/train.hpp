// Training a Network: mini-batch Adam on the weighted binary cross-entropy, gradient clipping
// by norm, dropout, and early stopping on a stratified validation split of the training data.
#pragma once

#include <vita_seqnn/network.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace vita::seqnn {

// torch.optim.Adam with its defaults and its update formula (no weight decay, no amsgrad).
class Adam {
 public:
  explicit Adam(const Network& net, double learning_rate = 1e-3, double beta1 = 0.9, double beta2 = 0.999,
                double eps = 1e-8);
  void step(Network& net, const std::vector<Eigen::MatrixXd>& gradient);
  long steps() const { return t_; }

 private:
  double lr_, beta1_, beta2_, eps_;
  long t_ = 0;
  std::vector<Eigen::MatrixXd> m_, v_;
};

// Scales the gradient so that its global L2 norm is at most max_norm (as
// torch.nn.utils.clip_grad_norm_); returns the norm before clipping.
double clip_gradient_norm(std::vector<Eigen::MatrixXd>& gradient, double max_norm);

struct EpochReport {
  int epoch = 0;  // 1-based
  int max_epochs = 0;
  double train_loss = 0;       // mean over the epoch's batches, with dropout
  double validation_loss = 0;  // NaN without a validation split
  int best_epoch = 0;
};

struct FitOptions {
  int max_epochs = 100;
  int batch_size = 32;
  double learning_rate = 1e-3;
  // Weight of each class's samples in the loss ({weight of 0, weight of 1}). Equal by default:
  // the training tool balances its folds with NearMiss first; balanced_class_weights() gives
  // the inverse-frequency weights for data that are not balanced.
  std::array<double, 2> class_weights{1.0, 1.0};
  // Fraction of the training data held out (stratified) for early stopping; 0 trains for
  // max_epochs on everything and keeps the last weights.
  double validation_fraction = 0.2;
  // One group (subject) per sequence, or empty. With groups, whole groups are held out for
  // validation: windows of one subject overlap, and a window-level split would validate on
  // what training saw and stop too late.
  std::vector<std::string> validation_groups;
  int patience = 10;       // epochs without a better validation loss before stopping
  double clip_norm = 1.0;  // <= 0: no clipping; RNN gradients can explode on long runs
  std::uint64_t seed = 1;  // validation split, shuffling and dropout
  // Called after every epoch (from the fitting thread); returning false stops training.
  std::function<bool(const EpochReport&)> on_epoch;
};

struct History {
  std::vector<double> train_loss;       // per epoch
  std::vector<double> validation_loss;  // per epoch (empty without a validation split)
  int best_epoch = 0;                   // 1-based; its weights are the network's after fit
  bool stopped_early = false;
};

// Trains `net` in place on raw sequences (normalised with the network's normalisation) and
// labels 0/1, optionally weighted per sample. Sequences may differ in length: a batch holds
// sequences of one length. std::invalid_argument on mismatched sizes, labels or shapes.
History fit(Network& net, const std::vector<Sequence>& sequences, const std::vector<int>& labels,
            const FitOptions& options, const std::vector<double>& sample_weights = {});

struct ValidationSplit {
  std::vector<std::size_t> train, validation;  // indices
};

// Holds out `fraction` of the samples: without groups, that fraction of each class at random
// (stratified); with groups (one per sample), whole groups at random until the held-out samples
// reach the fraction, at least one group on each side. std::invalid_argument when the sizes
// differ or there is one group only.
ValidationSplit validation_split(const std::vector<int>& labels, const std::vector<std::string>& groups,
                                 double fraction, Rng& rng);

// n / (2 n_c) for each class c: each class weighs as much as the other in the loss.
std::array<double, 2> balanced_class_weights(const std::vector<int>& labels);

}  // namespace vita::seqnn
