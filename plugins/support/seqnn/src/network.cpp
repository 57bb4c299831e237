// The forward and backward passes. A batch of B sequences of T steps is one matrix per layer,
// features x (T*B), time step t in columns [t*B, (t+1)*B): the input projections of all steps
// are then one matrix product, and only the recurrent products go step by step.
#include <vita_seqnn/network.hpp>

#include <cmath>
#include <map>
#include <stdexcept>

namespace vita::seqnn {

namespace {

using Mat = Eigen::MatrixXd;
template <typename S>
using MatOf = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;

int directions(const Architecture& a) { return a.bidirectional ? 2 : 1; }
int gate_count(const Architecture& a) { return a.cell == Cell::lstm ? 4 : 3; }

template <typename Derived>
auto sigmoid(const Eigen::MatrixBase<Derived>& x) {
  using S = typename Derived::Scalar;
  return (S(1) / (S(1) + (-x.array()).exp())).matrix();
}
template <typename Derived>
auto tanh_of(const Eigen::MatrixBase<Derived>& x) {
  return x.array().tanh().matrix();
}

// What one direction of one layer keeps for its backward pass (all H x T*B, gates G*H x T*B).
// The forward pass runs in double for training and in float for Predictor.
template <typename S>
struct DirectionCache {
  MatOf<S> h, hprev;
  MatOf<S> c, cprev;  // LSTM cell states
  MatOf<S> gates;     // activated: LSTM [i f g o], GRU [r z n]
  MatOf<S> hn;        // GRU: W_hn h_prev + b_hn, which the reset gate scales
};

template <typename S>
struct LayerCache {
  MatOf<S> input;  // this layer's input, after the previous layer's dropout
  DirectionCache<S> dir[2];
  MatOf<S> dropout_mask;  // on this layer's output, for the next layer (empty: none)
};

template <typename S>
struct Pass {
  int steps = 0, batch = 0;
  std::vector<LayerCache<S>> layers;
  MatOf<S> head_mask;  // on the features (empty: none)
  MatOf<S> features;   // D x B, after the head's dropout
  Eigen::Matrix<S, 1, Eigen::Dynamic> logits;
};

template <typename S>
struct DirectionParams {
  const MatOf<S>& w_ih;
  const MatOf<S>& w_hh;
  const MatOf<S>& b_ih;
  const MatOf<S>& b_hh;
};

template <typename S>
DirectionParams<S> direction_params(const std::vector<MatOf<S>>& p, int layer, int dirs, int d) {
  const std::size_t base = static_cast<std::size_t>((layer * dirs + d) * 4);
  return {p[base], p[base + 1], p[base + 2], p[base + 3]};
}

template <typename S>
void run_direction(Cell cell, const DirectionParams<S>& p, const MatOf<S>& x, int steps, int batch, bool reverse,
                   DirectionCache<S>& c) {
  using M = MatOf<S>;
  const Eigen::Index hidden = p.w_hh.cols();
  M projected = p.w_ih * x;
  if (cell == Cell::lstm) projected.colwise() += (p.b_ih + p.b_hh).col(0);
  else projected.colwise() += p.b_ih.col(0);
  const Eigen::Index cols = static_cast<Eigen::Index>(steps) * batch;
  c.h.resize(hidden, cols);
  c.hprev.resize(hidden, cols);
  c.gates.resize(projected.rows(), cols);
  if (cell == Cell::lstm) {
    c.c.resize(hidden, cols);
    c.cprev.resize(hidden, cols);
  } else {
    c.hn.resize(hidden, cols);
  }
  M h = M::Zero(hidden, batch), cs = M::Zero(hidden, batch);
  for (int s = 0; s < steps; ++s) {
    const Eigen::Index at = static_cast<Eigen::Index>(reverse ? steps - 1 - s : s) * batch;
    c.hprev.middleCols(at, batch) = h;
    auto gates = c.gates.middleCols(at, batch);
    if (cell == Cell::lstm) {
      const M a = projected.middleCols(at, batch) + p.w_hh * h;
      gates.topRows(2 * hidden) = sigmoid(a.topRows(2 * hidden));
      gates.middleRows(2 * hidden, hidden) = tanh_of(a.middleRows(2 * hidden, hidden));
      gates.bottomRows(hidden) = sigmoid(a.bottomRows(hidden));
      c.cprev.middleCols(at, batch) = cs;
      cs = (gates.middleRows(hidden, hidden).array() * cs.array() +
            gates.topRows(hidden).array() * gates.middleRows(2 * hidden, hidden).array())
               .matrix();
      c.c.middleCols(at, batch) = cs;
      h = (gates.bottomRows(hidden).array() * cs.array().tanh()).matrix();
    } else {
      M from_h = p.w_hh * h;
      from_h.colwise() += p.b_hh.col(0);
      const auto in = projected.middleCols(at, batch);
      gates.topRows(2 * hidden) = sigmoid(in.topRows(2 * hidden) + from_h.topRows(2 * hidden));
      c.hn.middleCols(at, batch) = from_h.bottomRows(hidden);
      gates.bottomRows(hidden) =
          tanh_of(in.bottomRows(hidden) + (gates.topRows(hidden).array() * from_h.bottomRows(hidden).array()).matrix());
      const auto z = gates.middleRows(hidden, hidden).array();
      h = ((S(1) - z) * gates.bottomRows(hidden).array() + z * h.array()).matrix();
    }
    c.h.middleCols(at, batch) = h;
  }
}

struct DirectionGrads {
  Mat& w_ih;
  Mat& w_hh;
  Mat& b_ih;
  Mat& b_hh;
};

// Backpropagation through time for one direction: d_h is the loss's gradient with respect to
// this direction's state at each step from above (the next layer or the head). Adds the
// parameters' gradients into g and returns the gradient with respect to the input.
Mat backward_direction(Cell cell, const DirectionParams<double>& p, const Mat& x, int steps, int batch, bool reverse,
                       const DirectionCache<double>& c, const Mat& d_h, const DirectionGrads& g) {
  const Eigen::Index hidden = p.w_hh.cols();
  const Eigen::Index cols = static_cast<Eigen::Index>(steps) * batch;
  Mat d_in(c.gates.rows(), cols);  // the loss's gradient with respect to the pre-activations
  Mat d_rec;                       // GRU: the same for the recurrent projection (its n part differs)
  if (cell == Cell::gru) d_rec.resize(c.gates.rows(), cols);
  Mat dh_next = Mat::Zero(hidden, batch), dc_next = Mat::Zero(hidden, batch);
  for (int s = steps - 1; s >= 0; --s) {
    const Eigen::Index at = static_cast<Eigen::Index>(reverse ? steps - 1 - s : s) * batch;
    const Mat dh = d_h.middleCols(at, batch) + dh_next;
    const auto gates = c.gates.middleCols(at, batch);
    auto da = d_in.middleCols(at, batch);
    if (cell == Cell::lstm) {
      const auto i = gates.topRows(hidden).array(), f = gates.middleRows(hidden, hidden).array(),
                 gg = gates.middleRows(2 * hidden, hidden).array(), o = gates.bottomRows(hidden).array();
      const Eigen::ArrayXXd tc = c.c.middleCols(at, batch).array().tanh();
      const Eigen::ArrayXXd dc = dh.array() * o * (1.0 - tc.square()) + dc_next.array();
      da.topRows(hidden) = (dc * gg * i * (1.0 - i)).matrix();
      da.middleRows(hidden, hidden) = (dc * c.cprev.middleCols(at, batch).array() * f * (1.0 - f)).matrix();
      da.middleRows(2 * hidden, hidden) = (dc * i * (1.0 - gg.square())).matrix();
      da.bottomRows(hidden) = (dh.array() * tc * o * (1.0 - o)).matrix();
      dc_next = (dc * f).matrix();
      dh_next = p.w_hh.transpose() * da;
    } else {
      const auto r = gates.topRows(hidden).array(), z = gates.middleRows(hidden, hidden).array(),
                 n = gates.bottomRows(hidden).array();
      const auto hprev = c.hprev.middleCols(at, batch).array();
      const Eigen::ArrayXXd dan = dh.array() * (1.0 - z) * (1.0 - n.square());
      da.topRows(hidden) = (dan * c.hn.middleCols(at, batch).array() * r * (1.0 - r)).matrix();
      da.middleRows(hidden, hidden) = (dh.array() * (hprev - n) * z * (1.0 - z)).matrix();
      da.bottomRows(hidden) = dan.matrix();
      auto dr = d_rec.middleCols(at, batch);
      dr.topRows(2 * hidden) = da.topRows(2 * hidden);
      dr.bottomRows(hidden) = (dan * r).matrix();
      dh_next = (dh.array() * z).matrix() + p.w_hh.transpose() * dr;
    }
  }
  const Mat& d_recurrent = cell == Cell::lstm ? d_in : d_rec;
  g.w_ih.noalias() += d_in * x.transpose();
  g.b_ih += d_in.rowwise().sum();
  g.w_hh.noalias() += d_recurrent * c.hprev.transpose();
  g.b_hh += d_recurrent.rowwise().sum();
  return p.w_ih.transpose() * d_in;
}

// Inverted dropout: keeps each unit with probability 1 - rate and scales it by 1 / (1 - rate).
template <typename S>
MatOf<S> dropout_mask(Eigen::Index rows, Eigen::Index cols, double rate, Rng* rng) {
  if (!rng) return {};
  MatOf<S> m(rows, cols);
  const S scale = static_cast<S>(1.0 / (1.0 - rate));
  for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = rng->uniform() < rate ? S(0) : scale;
  return m;
}

double softplus(double z) { return std::max(z, 0.0) + std::log1p(std::exp(-std::abs(z))); }

}  // namespace

std::uint64_t Rng::next() {
  std::uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

double Rng::uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

// The modulo's bias is n / 2^64: nothing at these sizes.
std::size_t Rng::below(std::size_t n) { return static_cast<std::size_t>(next() % n); }

std::string model_name(const Architecture& arch) {
  return std::string(arch.bidirectional ? "bi" : "") + (arch.cell == Cell::lstm ? "lstm" : "gru");
}

void set_model_name(Architecture& arch, const std::string& name) {
  static const std::map<std::string, std::pair<Cell, bool>> names{{"lstm", {Cell::lstm, false}},
                                                                  {"gru", {Cell::gru, false}},
                                                                  {"bilstm", {Cell::lstm, true}},
                                                                  {"bigru", {Cell::gru, true}}};
  const auto it = names.find(name);
  if (it == names.end()) throw std::invalid_argument("unknown model '" + name + "' (lstm, gru, bilstm or bigru)");
  arch.cell = it->second.first;
  arch.bidirectional = it->second.second;
}

void validate(const Architecture& a) {
  if (a.inputs < 1) throw std::invalid_argument("architecture: inputs " + std::to_string(a.inputs) + " (at least 1)");
  if (a.hidden < 1) throw std::invalid_argument("architecture: hidden " + std::to_string(a.hidden) + " (at least 1)");
  if (a.layers < 1 || a.layers > 3)
    throw std::invalid_argument("architecture: layers " + std::to_string(a.layers) + " (1 to 3)");
  if (!(a.dropout >= 0.0 && a.dropout < 1.0))
    throw std::invalid_argument("architecture: dropout " + std::to_string(a.dropout) + " (0 <= dropout < 1)");
}

Network::Network(const Architecture& arch, std::uint64_t seed) : arch_(arch) {
  validate(arch_);
  const int dirs = directions(arch_);
  const Eigen::Index gates = static_cast<Eigen::Index>(gate_count(arch_)) * arch_.hidden;
  Rng rng(seed);
  auto add = [&](std::string name, Eigen::Index rows, Eigen::Index cols, double bound) {
    Mat m(rows, cols);
    for (Eigen::Index k = 0; k < m.size(); ++k) m.data()[k] = rng.uniform(-bound, bound);
    names_.push_back(std::move(name));
    params_.push_back(std::move(m));
  };
  const double bound = 1.0 / std::sqrt(static_cast<double>(arch_.hidden));
  for (int l = 0; l < arch_.layers; ++l) {
    const Eigen::Index in = l == 0 ? arch_.inputs : static_cast<Eigen::Index>(arch_.hidden) * dirs;
    for (int d = 0; d < dirs; ++d) {
      const std::string suffix = "_l" + std::to_string(l) + (d == 1 ? "_reverse" : "");
      add("weight_ih" + suffix, gates, in, bound);
      add("weight_hh" + suffix, gates, arch_.hidden, bound);
      add("bias_ih" + suffix, gates, 1, bound);
      add("bias_hh" + suffix, gates, 1, bound);
    }
  }
  const Eigen::Index features = static_cast<Eigen::Index>(arch_.hidden) * dirs;
  const double head_bound = 1.0 / std::sqrt(static_cast<double>(features));
  add("head.weight", 1, features, head_bound);
  add("head.bias", 1, 1, head_bound);
  mean_ = Eigen::RowVectorXd::Zero(arch_.inputs);
  sd_ = Eigen::RowVectorXd::Ones(arch_.inputs);
}

Eigen::Index Network::parameter_count() const {
  Eigen::Index n = 0;
  for (const auto& p : params_) n += p.size();
  return n;
}

void Network::set_inputs(std::vector<std::string> names) {
  if (!names.empty() && static_cast<int>(names.size()) != arch_.inputs)
    throw std::invalid_argument(std::to_string(names.size()) + " input names for a network of " +
                                std::to_string(arch_.inputs) + " inputs");
  inputs_ = std::move(names);
}

void Network::set_normalisation(Eigen::RowVectorXd mean, Eigen::RowVectorXd sd) {
  if (mean.size() != arch_.inputs || sd.size() != arch_.inputs)
    throw std::invalid_argument("normalisation of " + std::to_string(mean.size()) + " means and " +
                                std::to_string(sd.size()) + " sds for a network of " + std::to_string(arch_.inputs) +
                                " inputs");
  for (Eigen::Index j = 0; j < sd.size(); ++j)
    if (!(sd(j) > 0) || !std::isfinite(sd(j)) || !std::isfinite(mean(j)))
      throw std::invalid_argument("normalisation of input " + std::to_string(j) + ": mean " + std::to_string(mean(j)) +
                                  ", sd " + std::to_string(sd(j)) + " (sd must be positive and both finite)");
  mean_ = std::move(mean);
  sd_ = std::move(sd);
}

namespace {

void check_sequence_for(const Architecture& arch, const Sequence& s) {
  if (s.cols() != arch.inputs)
    throw std::invalid_argument("a sequence of " + std::to_string(s.cols()) + " features; the network expects " +
                                std::to_string(arch.inputs));
  if (s.rows() < 1) throw std::invalid_argument("an empty sequence (no time step)");
  if (!s.allFinite()) throw std::invalid_argument("a sequence with a value that is not finite (NaN or infinite)");
}

}  // namespace

void Network::check_sequence(const Sequence& s) const { check_sequence_for(arch_, s); }

namespace {

// The forward pass of a batch of equal-length sequences. With `rng`, dropout masks are drawn
// from it; without, there is no dropout.
template <typename S>
Pass<S> forward(const Architecture& a, const std::vector<MatOf<S>>& p, const Eigen::RowVectorXd& mean,
                const Eigen::RowVectorXd& sd, const std::vector<const Sequence*>& batch, Rng* rng) {
  using M = MatOf<S>;
  Pass<S> pass;
  pass.batch = static_cast<int>(batch.size());
  pass.steps = static_cast<int>(batch.front()->rows());
  const int dirs = directions(a), steps = pass.steps, b = pass.batch;
  const Eigen::Index hidden = a.hidden;
  const bool dropping = rng && a.dropout > 0;
  pass.layers.resize(static_cast<std::size_t>(a.layers));
  M& x0 = pass.layers[0].input;
  x0.resize(a.inputs, static_cast<Eigen::Index>(steps) * b);
  for (int k = 0; k < b; ++k) {
    if (batch[static_cast<std::size_t>(k)]->rows() != steps)
      throw std::invalid_argument("a batch of sequences of different lengths");
    const M normalised =
        ((batch[static_cast<std::size_t>(k)]->rowwise() - mean).array().rowwise() / sd.array()).template cast<S>();
    for (int t = 0; t < steps; ++t) x0.col(static_cast<Eigen::Index>(t) * b + k) = normalised.row(t).transpose();
  }
  for (int l = 0; l < a.layers; ++l) {
    LayerCache<S>& layer = pass.layers[static_cast<std::size_t>(l)];
    for (int d = 0; d < dirs; ++d)
      run_direction<S>(a.cell, direction_params<S>(p, l, dirs, d), layer.input, steps, b, d == 1, layer.dir[d]);
    if (l + 1 < a.layers) {
      M& next = pass.layers[static_cast<std::size_t>(l + 1)].input;
      next.resize(hidden * dirs, static_cast<Eigen::Index>(steps) * b);
      for (int d = 0; d < dirs; ++d) next.middleRows(d * hidden, hidden) = layer.dir[d].h;
      if (dropping) {
        layer.dropout_mask = dropout_mask<S>(next.rows(), next.cols(), a.dropout, rng);
        next.array() *= layer.dropout_mask.array();
      }
    }
  }
  // The head reads each direction's state after its last step: the forward direction's at the
  // last time step, the backward direction's at the first (PyTorch's h_n).
  const LayerCache<S>& last = pass.layers.back();
  pass.features.resize(hidden * dirs, b);
  pass.features.topRows(hidden) = last.dir[0].h.middleCols(static_cast<Eigen::Index>(steps - 1) * b, b);
  if (dirs == 2) pass.features.bottomRows(hidden) = last.dir[1].h.leftCols(b);
  if (dropping) {
    pass.head_mask = dropout_mask<S>(pass.features.rows(), b, a.dropout, rng);
    pass.features.array() *= pass.head_mask.array();
  }
  const M& head_w = p[p.size() - 2];
  const M& head_b = p.back();
  pass.logits = (head_w * pass.features).row(0).array() + head_b(0, 0);
  return pass;
}

void check_batch(const std::vector<const Sequence*>& batch, const std::vector<int>& labels,
                 const std::vector<double>& weights) {
  if (batch.empty()) throw std::invalid_argument("an empty batch");
  if (labels.size() != batch.size() || weights.size() != batch.size())
    throw std::invalid_argument("a batch of " + std::to_string(batch.size()) + " sequences with " +
                                std::to_string(labels.size()) + " labels and " + std::to_string(weights.size()) +
                                " weights");
}

double batch_loss(const Pass<double>& pass, const std::vector<int>& labels, const std::vector<double>& weights) {
  double sum = 0;
  for (int k = 0; k < pass.batch; ++k) {
    const double z = pass.logits(k);
    sum += weights[static_cast<std::size_t>(k)] * (softplus(z) - labels[static_cast<std::size_t>(k)] * z);
  }
  return sum / pass.batch;
}

}  // namespace

double Network::predict(const Sequence& sequence) const { return 1.0 / (1.0 + std::exp(-logit(sequence))); }

double Network::logit(const Sequence& sequence) const {
  check_sequence(sequence);
  return forward<double>(arch_, params_, mean_, sd_, {&sequence}, nullptr).logits(0);
}

Eigen::VectorXd Network::encode(const Sequence& sequence) const {
  check_sequence(sequence);
  return forward<double>(arch_, params_, mean_, sd_, {&sequence}, nullptr).features.col(0);
}

Eigen::VectorXd Network::predict(const std::vector<Sequence>& sequences) const {
  // Sequences of one length go through together, at most 256 at a time.
  std::map<Eigen::Index, std::vector<std::size_t>> by_length;
  for (std::size_t i = 0; i < sequences.size(); ++i) {
    check_sequence(sequences[i]);
    by_length[sequences[i].rows()].push_back(i);
  }
  Eigen::VectorXd out(static_cast<Eigen::Index>(sequences.size()));
  for (const auto& [length, indices] : by_length) {
    for (std::size_t from = 0; from < indices.size(); from += 256) {
      std::vector<const Sequence*> batch;
      for (std::size_t k = from; k < std::min(indices.size(), from + 256); ++k) batch.push_back(&sequences[indices[k]]);
      const Pass<double> pass = forward<double>(arch_, params_, mean_, sd_, batch, nullptr);
      for (std::size_t k = 0; k < batch.size(); ++k)
        out(static_cast<Eigen::Index>(indices[from + k])) =
            1.0 / (1.0 + std::exp(-pass.logits(static_cast<Eigen::Index>(k))));
    }
  }
  return out;
}

double Network::loss(const std::vector<const Sequence*>& batch, const std::vector<int>& labels,
                     const std::vector<double>& weights) const {
  check_batch(batch, labels, weights);
  for (const Sequence* s : batch) check_sequence(*s);
  return batch_loss(forward<double>(arch_, params_, mean_, sd_, batch, nullptr), labels, weights);
}

double Network::loss_and_gradient(const std::vector<const Sequence*>& batch, const std::vector<int>& labels,
                                  const std::vector<double>& weights, std::vector<Eigen::MatrixXd>& gradient,
                                  std::uint64_t dropout_seed) const {
  check_batch(batch, labels, weights);
  for (const Sequence* s : batch) check_sequence(*s);
  Rng rng(dropout_seed);
  const Pass<double> pass = forward<double>(arch_, params_, mean_, sd_, batch, dropout_seed != 0 ? &rng : nullptr);
  const double loss = batch_loss(pass, labels, weights);

  gradient.resize(params_.size());
  for (std::size_t k = 0; k < params_.size(); ++k) gradient[k] = Mat::Zero(params_[k].rows(), params_[k].cols());
  const int dirs = directions(arch_), steps = pass.steps, b = pass.batch;
  const Eigen::Index hidden = arch_.hidden;
  // d loss / d logit_k = weight_k (sigmoid(z_k) - label_k) / B
  Eigen::RowVectorXd d_logits(b);
  for (int k = 0; k < b; ++k) {
    const double p = 1.0 / (1.0 + std::exp(-pass.logits(k)));
    d_logits(k) = weights[static_cast<std::size_t>(k)] * (p - labels[static_cast<std::size_t>(k)]) / b;
  }
  gradient[params_.size() - 2] = d_logits * pass.features.transpose();
  gradient.back()(0, 0) = d_logits.sum();
  Mat d_features = params_[params_.size() - 2].transpose() * d_logits;
  if (pass.head_mask.size() > 0) d_features.array() *= pass.head_mask.array();

  // The gradient with respect to the current layer's output (all directions stacked).
  Mat d_out = Mat::Zero(hidden * dirs, static_cast<Eigen::Index>(steps) * b);
  d_out.topRows(hidden).middleCols(static_cast<Eigen::Index>(steps - 1) * b, b) = d_features.topRows(hidden);
  if (dirs == 2) d_out.bottomRows(hidden).leftCols(b) = d_features.bottomRows(hidden);
  for (int l = arch_.layers - 1; l >= 0; --l) {
    const LayerCache<double>& layer = pass.layers[static_cast<std::size_t>(l)];
    Mat d_in = Mat::Zero(layer.input.rows(), layer.input.cols());
    for (int d = 0; d < dirs; ++d) {
      const std::size_t base = static_cast<std::size_t>((l * dirs + d) * 4);
      d_in += backward_direction(arch_.cell, direction_params<double>(params_, l, dirs, d), layer.input, steps, b,
                                 d == 1, layer.dir[d], d_out.middleRows(d * hidden, hidden),
                                 {gradient[base], gradient[base + 1], gradient[base + 2], gradient[base + 3]});
    }
    if (l > 0) {
      const Mat& mask = pass.layers[static_cast<std::size_t>(l - 1)].dropout_mask;
      if (mask.size() > 0) d_in.array() *= mask.array();
      d_out = std::move(d_in);
    }
  }
  return loss;
}

Predictor::Predictor(const Network& net)
    : arch_(net.architecture()), inputs_(net.inputs()), mean_(net.mean()), sd_(net.sd()) {
  for (const auto& p : net.parameters()) params_.push_back(p.cast<float>());
}

double Predictor::predict(const Sequence& sequence) const {
  check_sequence_for(arch_, sequence);
  const double z = forward<float>(arch_, params_, mean_, sd_, {&sequence}, nullptr).logits(0);
  return 1.0 / (1.0 + std::exp(-z));
}

}  // namespace vita::seqnn
