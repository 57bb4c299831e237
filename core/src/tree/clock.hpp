// Where the tree reads the time. Wait, Timeout and WaitMessage measure on the steady clock;
// tests swap it for one they advance by hand, so timing behaviour is checked without sleeping.
#pragma once

#include <chrono>
#include <functional>

namespace vita::core::bt {

using SteadyTime = std::chrono::steady_clock::time_point;
using ClockFn = std::function<SteadyTime()>;

// While one lives, trees built on this thread read their time from `now` for their whole
// life (the clock is captured at build, so later trees are not affected by its end).
class ClockOverride {
 public:
  explicit ClockOverride(ClockFn now);
  ~ClockOverride();
  ClockOverride(const ClockOverride&) = delete;
  ClockOverride& operator=(const ClockOverride&) = delete;

 private:
  ClockFn previous_;
};

// The clock a tree built now on this thread uses: the innermost override, else steady_clock.
ClockFn clock_for_new_tree();

}  // namespace vita::core::bt
