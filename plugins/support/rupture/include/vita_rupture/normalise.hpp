// z-normalisation with statistics from the training windows only (docs/rupture.md).
#pragma once

#include "vita_rupture/windows.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace vita::rupture {

// Per feature, the mean and the population standard deviation over every second of the
// training windows that have the modality (a window's seconds count once per window, as in
// the training tensor). A feature with sd below 1e-12 gets sd 1, so it maps to 0.
struct ZStats {
  Eigen::RowVectorXd audio_mean, audio_sd;  // 25 each
  Eigen::RowVectorXd face_mean, face_sd;    // 35 each
};

// Throws std::invalid_argument when `train` is empty or names a window out of range.
ZStats fit_zstats(const std::vector<Window>& windows, const std::vector<std::size_t>& train);
// (x - mean) / sd for each present modality; a missing one stays zeros, the training mean.
void apply_zstats(const ZStats& stats, Window& window);
void apply_zstats(const ZStats& stats, std::vector<Window>& windows);

}  // namespace vita::rupture
