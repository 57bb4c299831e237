// The intervals between a benchmark sender's messages, shared by bench.source and the raw
// cppzmq sender of vita_bench so that both modes draw from one distribution: each interval
// uniform in period x [1 - jitter, 1 + jitter] (jitter 0: a fixed grid), from a fixed seed.
#pragma once

#include <chrono>
#include <random>

namespace vita_bench {

class SendIntervals {
 public:
  SendIntervals(std::chrono::nanoseconds period, double jitter)
      : period_ns_(static_cast<double>(period.count())), factor_(1.0 - jitter, 1.0 + jitter), rng_(1) {}

  std::chrono::nanoseconds next() {
    return std::chrono::nanoseconds(static_cast<long long>(period_ns_ * factor_(rng_)));
  }

 private:
  double period_ns_;
  std::uniform_real_distribution<double> factor_;
  std::mt19937_64 rng_;
};

}  // namespace vita_bench
