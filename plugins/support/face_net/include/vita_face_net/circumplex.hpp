// Valence and arousal from the seven expression probabilities, by placing each expression on
// Russell's circumplex of affect (the table and its reasoning: the plugin's README.md), and an
// exponential smoother over time.
#pragma once

#include "vita_face_net/expression_net.hpp"

#include <array>
#include <cstdint>
#include <string_view>

namespace vita::face_net {

struct Affect {
  double valence = 0;  // -1 unpleasant .. +1 pleasant
  double arousal = 0;  // -1 sleepy, deactivated .. +1 aroused, activated
};

// Where one expression sits: at `angle_deg` on the circle (0 = pleasure, 90 = arousal,
// counter-clockwise), `radius` from the centre (0 puts it at the neutral origin).
struct CircumplexPoint {
  std::string_view label;
  double angle_deg;
  double radius;
  Affect point() const;
};

// In kExpressionLabels order.
const std::array<CircumplexPoint, 7>& circumplex_table();

// The probability-weighted mean of the expressions' points: valence = sum p_k cos(angle_k) r_k,
// arousal = sum p_k sin(angle_k) r_k. Both stay in [-1, 1] when the probabilities sum to 1.
Affect to_affect(const Expressions& probabilities);

// First-order low-pass filter with time constant tau: y += (1 - exp(-dt / tau)) * (x - y),
// dt from the samples' time stamps, so an uneven frame rate weighs each sample by the time it
// covers. The first sample is taken as it is; tau = 0 passes samples through; a sample not
// later than the previous one (dt <= 0) leaves the output unchanged.
class AffectSmoother {
 public:
  explicit AffectSmoother(double time_constant_s) : tau_s_(time_constant_s) {}
  Affect update(const Affect& sample, std::int64_t t_ns);
  bool primed() const { return primed_; }
  const Affect& value() const { return value_; }

 private:
  double tau_s_;
  bool primed_ = false;
  std::int64_t last_ns_ = 0;
  Affect value_;
};

}  // namespace vita::face_net
