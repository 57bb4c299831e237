// Cross-validation folds as the paper's protocol: k-fold, stratified and subject-independent
// (all of a subject's windows on one side of every split), repeated with different seeds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace vita::rupture {

struct FoldOptions {
  int folds = 5;
  int repeats = 10;
  std::uint64_t seed = 1;  // the same seed gives the same folds, on any platform
};

struct Fold {
  int repeat = 0, fold = 0;              // 0-based
  std::vector<std::size_t> train, test;  // sample indices, ascending
};

// repeats x folds splits, repeat by repeat. Each repeat shuffles the subjects with its own
// seed, then places them, the largest first, each in the fold that keeps every class's share
// across the folds most even (ties: the fold with fewest samples, then the first). Throws
// std::invalid_argument when the sizes differ, folds < 2, repeats < 1 or there are fewer
// subjects than folds.
std::vector<Fold> make_folds(const std::vector<std::string>& subjects, const std::vector<int>& labels,
                             const FoldOptions& options = {});

}  // namespace vita::rupture
