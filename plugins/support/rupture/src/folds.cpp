// Stratified, subject-independent k-fold cross-validation, repeated (docs/rupture.md).
#include "vita_rupture/folds.hpp"

#include "random.hpp"

#include <algorithm>
#include <limits>
#include <map>
#include <stdexcept>

namespace vita::rupture {

std::vector<Fold> make_folds(const std::vector<std::string>& subjects, const std::vector<int>& labels,
                             const FoldOptions& options) {
  if (subjects.size() != labels.size())
    throw std::invalid_argument("folds: " + std::to_string(subjects.size()) + " subjects but " +
                                std::to_string(labels.size()) + " labels");
  if (options.folds < 2) throw std::invalid_argument("folds: need at least 2 folds");
  if (options.repeats < 1) throw std::invalid_argument("folds: need at least 1 repeat");
  // Each subject's samples and class counts, subjects in order of first appearance.
  std::vector<std::string> order;
  std::map<std::string, std::size_t> index;
  std::map<int, std::size_t> class_index;
  for (int l : labels) class_index.emplace(l, class_index.size());
  const std::size_t classes = class_index.size();
  std::vector<std::vector<std::size_t>> members;
  std::vector<std::vector<double>> counts;
  for (std::size_t i = 0; i < subjects.size(); ++i) {
    auto [it, added] = index.emplace(subjects[i], order.size());
    if (added) order.push_back(subjects[i]), members.emplace_back(), counts.emplace_back(classes, 0.0);
    members[it->second].push_back(i);
    counts[it->second][class_index[labels[i]]] += 1;
  }
  const auto k = static_cast<std::size_t>(options.folds);
  if (order.size() < k)
    throw std::invalid_argument("folds: " + std::to_string(order.size()) + " subjects cannot make " +
                                std::to_string(k) + " subject-independent folds");
  std::vector<double> totals(classes, 0.0);
  for (const auto& c : counts)
    for (std::size_t j = 0; j < classes; ++j) totals[j] += c[j];

  std::vector<Fold> out;
  for (int rep = 0; rep < options.repeats; ++rep) {
    detail::Random random(options.seed * 1000003ull + static_cast<std::uint64_t>(rep));
    std::vector<std::size_t> groups(order.size());
    for (std::size_t g = 0; g < groups.size(); ++g) groups[g] = g;
    random.shuffle(groups);
    // The largest subjects first (the shuffle orders equal ones): the small ones even out.
    std::stable_sort(groups.begin(), groups.end(),
                     [&](std::size_t a, std::size_t b) { return members[a].size() > members[b].size(); });
    std::vector<std::vector<double>> fold_counts(k, std::vector<double>(classes, 0.0));
    std::vector<double> fold_size(k, 0.0);
    std::vector<std::size_t> fold_of(order.size(), 0);
    for (std::size_t g : groups) {
      // The fold that leaves every class's per-fold share (of that class's total) closest to
      // 1/k, summed over the classes and folds.
      std::size_t choice = 0;
      double best = std::numeric_limits<double>::infinity();
      for (std::size_t f = 0; f < k; ++f) {
        double cost = 0;
        for (std::size_t j = 0; j < classes; ++j)
          for (std::size_t h = 0; h < k; ++h) {
            const double share = (fold_counts[h][j] + (h == f ? counts[g][j] : 0.0)) / totals[j];
            cost += (share - 1.0 / static_cast<double>(k)) * (share - 1.0 / static_cast<double>(k));
          }
        // Equal costs (up to rounding): the fold with fewer samples.
        if (cost < best - 1e-12 || (cost <= best + 1e-12 && fold_size[f] < fold_size[choice])) choice = f, best = cost;
      }
      fold_of[g] = choice;
      for (std::size_t j = 0; j < classes; ++j) fold_counts[choice][j] += counts[g][j];
      fold_size[choice] += static_cast<double>(members[g].size());
    }
    for (std::size_t f = 0; f < k; ++f) {
      Fold fold;
      fold.repeat = rep;
      fold.fold = static_cast<int>(f);
      for (std::size_t i = 0; i < subjects.size(); ++i)
        (fold_of[index.at(subjects[i])] == f ? fold.test : fold.train).push_back(i);
      out.push_back(std::move(fold));
    }
  }
  return out;
}

}  // namespace vita::rupture
