// A synthetic rupture data set of the paper's shape, for tests and demos: NOT a model of real
// ruptures. docs/rupture.md ("The synthetic data set") describes its signatures.
#pragma once

#include "vita_rupture/data.hpp"

#include <cstdint>
#include <filesystem>
#include <vector>

namespace vita::rupture {

struct SynthOptions {
  std::uint64_t seed = 1;
  int recordings = 100;
  double minutes = 10;
  int subjects = 25;        // recordings are dealt to subjects in turn
  int rows_per_second = 1;  // 1: one row a second, as VITA's detectors publish
};

// The recordings in memory (id "s07-r2": subject s07's second recording), in the order
// load_directory reads their files back. Throws
// std::invalid_argument on an option out of range.
std::vector<Recording> synthesize(const SynthOptions& options = {});

// synthesize, then one <id>.csv per recording and a README.md saying what the set is into
// `dir` (created if needed). Returns the number of files written.
std::size_t write_synthetic(const SynthOptions& options, const std::filesystem::path& dir);

}  // namespace vita::rupture
