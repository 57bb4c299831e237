// NearMiss as imbalanced-learn implements it (formats.md section 5.2): the scores, the stable
// sorts that decide ties, and the order of sample_indices_.
#include "vita_rupture/near_miss.hpp"

#include <algorithm>
#include <map>
#include <numeric>
#include <stdexcept>
#include <string>

namespace vita::rupture {

namespace {

using Indices = std::vector<std::size_t>;

// Euclidean distances from sample `row` to the samples `to`, ascending; xt holds one sample per
// column, so that each is contiguous.
std::vector<double> sorted_distances(const Eigen::MatrixXd& xt, std::size_t row, const Indices& to) {
  std::vector<double> d(to.size());
  const auto r = static_cast<Eigen::Index>(row);
  for (std::size_t j = 0; j < to.size(); ++j) d[j] = (xt.col(r) - xt.col(static_cast<Eigen::Index>(to[j]))).norm();
  std::sort(d.begin(), d.end());
  return d;
}

// The sum of the first k (nearest) or last k (farthest) of ascending distances, added in
// ascending order so that equal distance sets give equal sums.
double sum_of(const std::vector<double>& d, std::size_t k, bool farthest) {
  const std::size_t n = std::min(k, d.size());
  const std::size_t from = farthest ? d.size() - n : 0;
  double s = 0;
  for (std::size_t j = from; j < from + n; ++j) s += d[j];
  return s;
}

// Positions 0..score.size()-1 in stable order of score (ascending, or descending keeping
// equal scores in index order, as Python's sorted(reverse=True)), the first n.
Indices best(const std::vector<double>& score, std::size_t n, bool largest) {
  Indices order(score.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return largest ? score[a] > score[b] : score[a] < score[b]; });
  if (order.size() > n) order.resize(n);
  return order;
}

}  // namespace

std::vector<std::size_t> near_miss(const Eigen::MatrixXd& x, const std::vector<int>& y, const NearMissOptions& o) {
  if (o.version < 1 || o.version > 3)
    throw std::invalid_argument("NearMiss: version must be 1, 2 or 3, got " + std::to_string(o.version));
  if (o.n_neighbors < 1) throw std::invalid_argument("NearMiss: n_neighbors must be at least 1");
  if (o.n_neighbors_ver3 < 1) throw std::invalid_argument("NearMiss: n_neighbors_ver3 must be at least 1");
  if (static_cast<std::size_t>(x.rows()) != y.size())
    throw std::invalid_argument("NearMiss: " + std::to_string(x.rows()) + " samples but " + std::to_string(y.size()) +
                                " labels");
  // Classes by first appearance (for the minority on a tie) and in ascending order (output).
  std::vector<int> first_seen;
  std::map<int, Indices> members;
  for (std::size_t i = 0; i < y.size(); ++i) {
    if (!members.count(y[i])) first_seen.push_back(y[i]);
    members[y[i]].push_back(i);
  }
  if (members.size() < 2) throw std::invalid_argument("NearMiss: needs at least two classes in the labels");
  int minority = first_seen.front();
  for (int c : first_seen)
    if (members[c].size() < members[minority].size()) minority = c;
  const Indices& m = members[minority];
  const std::size_t n = m.size();
  const auto k = static_cast<std::size_t>(o.n_neighbors);
  const auto k3 = static_cast<std::size_t>(o.n_neighbors_ver3);
  if (o.version != 2 && k > n)
    throw std::invalid_argument("NearMiss: n_neighbors " + std::to_string(k) + " is more than the " +
                                std::to_string(n) + " minority samples");

  const Eigen::MatrixXd xt = x.transpose();
  Indices out;
  for (const auto& [label, c] : members) {
    if (label == minority) {
      out.insert(out.end(), c.begin(), c.end());
      continue;
    }
    if (o.version == 1 || o.version == 2) {
      std::vector<double> score(c.size());
      for (std::size_t i = 0; i < c.size(); ++i) score[i] = sum_of(sorted_distances(xt, c[i], m), k, o.version == 2);
      for (auto p : best(score, n, false)) out.push_back(c[p]);
      continue;
    }
    // Version 3: the k3 samples of this class nearest each minority sample (ties: the lower
    // index), then, of those, the ones farthest from their k nearest minority samples.
    if (k3 > c.size())
      throw std::invalid_argument("NearMiss: n_neighbors_ver3 " + std::to_string(k3) + " is more than the " +
                                  std::to_string(c.size()) + " samples of class " + std::to_string(label));
    std::vector<char> candidate(c.size(), 0);
    for (auto mi : m) {
      std::vector<double> d(c.size());
      for (std::size_t i = 0; i < c.size(); ++i)
        d[i] = (xt.col(static_cast<Eigen::Index>(mi)) - xt.col(static_cast<Eigen::Index>(c[i]))).norm();
      for (auto p : best(d, k3, false)) candidate[p] = 1;
    }
    Indices s;
    for (std::size_t i = 0; i < c.size(); ++i)
      if (candidate[i]) s.push_back(i);
    std::vector<double> score(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) score[i] = sum_of(sorted_distances(xt, c[s[i]], m), k, false);
    for (auto p : best(score, n, true)) out.push_back(c[s[p]]);
  }
  return out;
}

Eigen::MatrixXd flatten(const std::vector<Window>& windows, const std::vector<std::size_t>& which, Inputs inputs) {
  const auto seqs = sequences(windows, which, inputs);
  if (seqs.empty()) return {};
  const Eigen::Index steps = seqs.front().rows(), features = seqs.front().cols();
  Eigen::MatrixXd out(static_cast<Eigen::Index>(seqs.size()), steps * features);
  for (std::size_t r = 0; r < seqs.size(); ++r) {
    if (seqs[r].rows() != steps || seqs[r].cols() != features)
      throw std::invalid_argument("NearMiss: windows of different shapes");
    for (Eigen::Index t = 0; t < steps; ++t)
      out.block(static_cast<Eigen::Index>(r), t * features, 1, features) = seqs[r].row(t);
  }
  return out;
}

std::vector<std::size_t> under_sample(const std::vector<Window>& windows, const std::vector<std::size_t>& train,
                                      const NearMissOptions& options, Inputs inputs) {
  std::vector<int> y;
  y.reserve(train.size());
  for (auto i : train) y.push_back(windows.at(i).label);
  std::vector<std::size_t> kept;
  for (auto p : near_miss(flatten(windows, train, inputs), y, options)) kept.push_back(train[p]);
  return kept;
}

}  // namespace vita::rupture
