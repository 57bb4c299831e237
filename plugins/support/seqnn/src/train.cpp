// Adam, gradient clipping, and fit(): shuffled mini-batches of one length, early stopping on a
// stratified validation split, the best epoch's weights restored.
#include <vita_seqnn/train.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>
#include <string>

namespace vita::seqnn {

Adam::Adam(const Network& net, double learning_rate, double beta1, double beta2, double eps)
    : lr_(learning_rate), beta1_(beta1), beta2_(beta2), eps_(eps) {
  for (const auto& p : net.parameters()) {
    m_.push_back(Eigen::MatrixXd::Zero(p.rows(), p.cols()));
    v_.push_back(Eigen::MatrixXd::Zero(p.rows(), p.cols()));
  }
}

void Adam::step(Network& net, const std::vector<Eigen::MatrixXd>& gradient) {
  auto& params = net.parameters();
  if (gradient.size() != params.size() || params.size() != m_.size())
    throw std::invalid_argument("Adam::step: a gradient of " + std::to_string(gradient.size()) + " tensors for " +
                                std::to_string(params.size()) + " parameters");
  ++t_;
  // torch.optim.Adam's single-tensor update, in its order of operations.
  const double bias_correction1 = 1.0 - std::pow(beta1_, static_cast<double>(t_));
  const double bias_correction2_sqrt = std::sqrt(1.0 - std::pow(beta2_, static_cast<double>(t_)));
  const double step_size = lr_ / bias_correction1;
  for (std::size_t k = 0; k < params.size(); ++k) {
    m_[k] = beta1_ * m_[k] + (1.0 - beta1_) * gradient[k];
    v_[k] = beta2_ * v_[k] + (1.0 - beta2_) * gradient[k].cwiseAbs2();
    const Eigen::ArrayXXd denom = v_[k].array().sqrt() / bias_correction2_sqrt + eps_;
    params[k].array() -= step_size * m_[k].array() / denom;
  }
}

double clip_gradient_norm(std::vector<Eigen::MatrixXd>& gradient, double max_norm) {
  double squared = 0;
  for (const auto& g : gradient) squared += g.squaredNorm();
  const double norm = std::sqrt(squared);
  const double coef = max_norm / (norm + 1e-6);
  if (coef < 1.0)
    for (auto& g : gradient) g *= coef;
  return norm;
}

std::array<double, 2> balanced_class_weights(const std::vector<int>& labels) {
  double counts[2] = {0, 0};
  for (int y : labels) {
    if (y != 0 && y != 1) throw std::invalid_argument("balanced_class_weights: label " + std::to_string(y));
    counts[y] += 1;
  }
  if (counts[0] == 0 || counts[1] == 0)
    throw std::invalid_argument("balanced_class_weights: only one class among " + std::to_string(labels.size()) +
                                " labels");
  const double n = counts[0] + counts[1];
  return {n / (2 * counts[0]), n / (2 * counts[1])};
}

namespace {

void shuffle(std::vector<std::size_t>& v, Rng& rng) {
  for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng.below(i)]);
}

// Batches of at most `size` indices, each of sequences of one length, in random order.
std::vector<std::vector<std::size_t>> make_batches(std::vector<std::size_t> indices,
                                                   const std::vector<Sequence>& sequences, int size, Rng& rng) {
  shuffle(indices, rng);
  std::map<Eigen::Index, std::vector<std::size_t>> by_length;
  for (std::size_t i : indices) by_length[sequences[i].rows()].push_back(i);
  std::vector<std::vector<std::size_t>> batches;
  for (const auto& [length, same] : by_length)
    for (std::size_t from = 0; from < same.size(); from += static_cast<std::size_t>(size))
      batches.emplace_back(
          same.begin() + static_cast<std::ptrdiff_t>(from),
          same.begin() + static_cast<std::ptrdiff_t>(std::min(same.size(), from + static_cast<std::size_t>(size))));
  for (std::size_t i = batches.size(); i > 1; --i) std::swap(batches[i - 1], batches[rng.below(i)]);
  return batches;
}

struct BatchData {
  std::vector<const Sequence*> x;
  std::vector<int> y;
  std::vector<double> w;
};

BatchData gather(const std::vector<std::size_t>& indices, const std::vector<Sequence>& sequences,
                 const std::vector<int>& labels, const std::vector<double>& weights) {
  BatchData b;
  for (std::size_t i : indices) {
    b.x.push_back(&sequences[i]);
    b.y.push_back(labels[i]);
    b.w.push_back(weights[i]);
  }
  return b;
}

// The mean per-sample loss over `indices` (without dropout), batch by batch.
double mean_loss(const Network& net, const std::vector<std::size_t>& indices, const std::vector<Sequence>& sequences,
                 const std::vector<int>& labels, const std::vector<double>& weights) {
  Rng unused(0);
  double sum = 0;
  for (const auto& batch : make_batches(indices, sequences, 256, unused)) {
    const BatchData b = gather(batch, sequences, labels, weights);
    sum += net.loss(b.x, b.y, b.w) * static_cast<double>(batch.size());
  }
  return sum / static_cast<double>(indices.size());
}

}  // namespace

ValidationSplit validation_split(const std::vector<int>& labels, const std::vector<std::string>& groups,
                                 double fraction, Rng& rng) {
  const std::size_t n = labels.size();
  ValidationSplit split;
  if (groups.empty()) {
    for (int c = 0; c < 2; ++c) {
      std::vector<std::size_t> of_class;
      for (std::size_t i = 0; i < n; ++i)
        if (labels[i] == c) of_class.push_back(i);
      shuffle(of_class, rng);
      const auto held = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(of_class.size())));
      split.validation.insert(split.validation.end(), of_class.begin(),
                              of_class.begin() + static_cast<std::ptrdiff_t>(held));
      split.train.insert(split.train.end(), of_class.begin() + static_cast<std::ptrdiff_t>(held), of_class.end());
    }
    return split;
  }
  if (groups.size() != n)
    throw std::invalid_argument("validation split: " + std::to_string(n) + " samples but " +
                                std::to_string(groups.size()) + " groups");
  std::map<std::string, std::vector<std::size_t>> members;
  for (std::size_t i = 0; i < n; ++i) members[groups[i]].push_back(i);
  if (members.size() < 2)
    throw std::invalid_argument("validation split: one group only ('" + groups.front() + "'), so none can be held out");
  std::vector<const std::vector<std::size_t>*> order;
  for (const auto& [name, indices] : members) order.push_back(&indices);
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.below(i)]);
  const double target = fraction * static_cast<double>(n);
  std::size_t k = 0;
  for (; k + 1 < order.size() && (k == 0 || static_cast<double>(split.validation.size()) < target); ++k)
    split.validation.insert(split.validation.end(), order[k]->begin(), order[k]->end());
  for (; k < order.size(); ++k) split.train.insert(split.train.end(), order[k]->begin(), order[k]->end());
  return split;
}

History fit(Network& net, const std::vector<Sequence>& sequences, const std::vector<int>& labels,
            const FitOptions& options, const std::vector<double>& sample_weights) {
  const std::size_t n = sequences.size();
  if (labels.size() != n)
    throw std::invalid_argument("fit: " + std::to_string(n) + " sequences but " + std::to_string(labels.size()) +
                                " labels");
  if (!sample_weights.empty() && sample_weights.size() != n)
    throw std::invalid_argument("fit: " + std::to_string(n) + " sequences but " +
                                std::to_string(sample_weights.size()) + " sample weights");
  if (n == 0) throw std::invalid_argument("fit: no training sequences");
  for (std::size_t i = 0; i < n; ++i) {
    if (labels[i] != 0 && labels[i] != 1)
      throw std::invalid_argument("fit: sequence " + std::to_string(i) + " has label " + std::to_string(labels[i]) +
                                  " (0 or 1)");
    if (sequences[i].cols() != net.architecture().inputs)
      throw std::invalid_argument("fit: sequence " + std::to_string(i) + " has " + std::to_string(sequences[i].cols()) +
                                  " features; the network expects " + std::to_string(net.architecture().inputs));
  }
  if (options.batch_size < 1 || options.max_epochs < 1 || options.patience < 1)
    throw std::invalid_argument("fit: batch_size, max_epochs and patience must be at least 1");
  if (!(options.validation_fraction >= 0 && options.validation_fraction < 1))
    throw std::invalid_argument("fit: validation_fraction " + std::to_string(options.validation_fraction) +
                                " (0 <= fraction < 1)");

  std::vector<double> weights(n);
  for (std::size_t i = 0; i < n; ++i)
    weights[i] =
        options.class_weights[static_cast<std::size_t>(labels[i])] * (sample_weights.empty() ? 1.0 : sample_weights[i]);

  Rng rng(options.seed);
  if (!options.validation_groups.empty() && options.validation_groups.size() != n)
    throw std::invalid_argument("fit: " + std::to_string(n) + " sequences but " +
                                std::to_string(options.validation_groups.size()) + " validation groups");
  auto [train, validation] = options.validation_fraction > 0
                                 ? validation_split(labels, options.validation_groups, options.validation_fraction, rng)
                                 : ValidationSplit{{}, {}};
  if (options.validation_fraction == 0)
    for (std::size_t i = 0; i < n; ++i) train.push_back(i);
  if (train.empty()) throw std::invalid_argument("fit: nothing left to train on after the validation split");
  const bool validating = !validation.empty();

  Adam adam(net, options.learning_rate);
  History history;
  double best_loss = std::numeric_limits<double>::infinity();
  std::vector<Eigen::MatrixXd> best_params = net.parameters();
  std::vector<Eigen::MatrixXd> gradient;
  for (int epoch = 1; epoch <= options.max_epochs; ++epoch) {
    double sum = 0;
    for (const auto& batch : make_batches(train, sequences, options.batch_size, rng)) {
      const BatchData b = gather(batch, sequences, labels, weights);
      const std::uint64_t dropout_seed = rng.next() | 1;  // never 0, which means no dropout
      sum += net.loss_and_gradient(b.x, b.y, b.w, gradient, dropout_seed) * static_cast<double>(batch.size());
      if (options.clip_norm > 0) clip_gradient_norm(gradient, options.clip_norm);
      adam.step(net, gradient);
    }
    history.train_loss.push_back(sum / static_cast<double>(train.size()));
    double validation_loss = std::numeric_limits<double>::quiet_NaN();
    if (validating) {
      validation_loss = mean_loss(net, validation, sequences, labels, weights);
      history.validation_loss.push_back(validation_loss);
      if (validation_loss < best_loss) {
        best_loss = validation_loss;
        best_params = net.parameters();
        history.best_epoch = epoch;
      }
    } else {
      history.best_epoch = epoch;
    }
    bool go_on = true;
    if (options.on_epoch)
      go_on =
          options.on_epoch({epoch, options.max_epochs, history.train_loss.back(), validation_loss, history.best_epoch});
    if (validating && epoch - history.best_epoch >= options.patience) {
      history.stopped_early = true;
      break;
    }
    if (!go_on) break;
  }
  if (validating) net.parameters() = best_params;
  return history;
}

}  // namespace vita::seqnn
