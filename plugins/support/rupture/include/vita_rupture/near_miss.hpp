// NearMiss under-sampling of the majority class(es), as imbalanced-learn's NearMiss does it
// (formats.md section 5): versions 1, 2 and 3, its tie order and its output order.
#pragma once

#include "vita_rupture/windows.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace vita::rupture {

struct NearMissOptions {
  int version = 1;           // 1 (imbalanced-learn's default), 2 or 3
  int n_neighbors = 3;       // k: minority neighbours a score sums
  int n_neighbors_ver3 = 3;  // version 3: majority neighbours of each minority sample
};

// imbalanced-learn's `sample_indices_` for sampling_strategy "auto": rows of `x` (one sample
// each, Euclidean distance) with labels `y`. Every class but the minority (the smallest; on a
// tie the first met in y) is cut to the minority's count. Classes come in ascending label
// order; a cut class's kept indices in score order (ties: lower index first), the minority's
// all in index order. Version 3 may keep fewer than the minority count (as imbalanced-learn,
// which warns). Throws std::invalid_argument on a bad option, one class only, or k larger
// than the samples it is drawn from (versions 1 and 3, as scikit-learn refuses it).
std::vector<std::size_t> near_miss(const Eigen::MatrixXd& x, const std::vector<int>& y,
                                   const NearMissOptions& options = {});

// One row per window: its matrices flattened time step by time step (the row-major reshape
// of numpy's (n, T, F) to (n, T F)); `both` puts a step's 25 audio then 35 face values.
Eigen::MatrixXd flatten(const std::vector<Window>& windows, const std::vector<std::size_t>& which, Inputs inputs);

// NearMiss on the training windows `train` (indices into `windows`), flattened as the paper
// fed them to it: the window indices kept, in near_miss's order.
std::vector<std::size_t> under_sample(const std::vector<Window>& windows, const std::vector<std::size_t>& train,
                                      const NearMissOptions& options = {}, Inputs inputs = Inputs::both);

}  // namespace vita::rupture
