#include "vita_face_net/circumplex.hpp"

#include <cmath>
#include <numbers>

namespace vita::face_net {

Affect CircumplexPoint::point() const {
  const double a = angle_deg * std::numbers::pi / 180.0;
  return {radius * std::cos(a), radius * std::sin(a)};
}

const std::array<CircumplexPoint, 7>& circumplex_table() {
  // Russell (1980) orders affect around the circle as pleasure 0, excitement 45, arousal 90,
  // distress 135, displeasure 180, depression 225, sleepiness 270, relaxation 315 degrees.
  // Each expression goes where its emotion word falls in that order (README.md, "Valence and
  // arousal"); neutral is the centre.
  static const std::array<CircumplexPoint, 7> table = {{
      {"neutral", 0.0, 0.0},
      {"happy", 15.0, 1.0},
      {"sad", 210.0, 1.0},
      {"angry", 105.0, 1.0},
      {"fearful", 120.0, 1.0},
      {"disgusted", 150.0, 1.0},
      {"surprised", 80.0, 1.0},
  }};
  return table;
}

Affect to_affect(const Expressions& probabilities) {
  Affect a;
  const auto& table = circumplex_table();
  for (std::size_t k = 0; k < table.size(); ++k) {
    const Affect p = table[k].point();
    a.valence += probabilities[k] * p.valence;
    a.arousal += probabilities[k] * p.arousal;
  }
  return a;
}

Affect AffectSmoother::update(const Affect& sample, std::int64_t t_ns) {
  if (!primed_ || tau_s_ <= 0) {
    primed_ = true;
    last_ns_ = t_ns;
    value_ = sample;
    return value_;
  }
  const double dt_s = static_cast<double>(t_ns - last_ns_) * 1e-9;
  if (dt_s <= 0) return value_;
  last_ns_ = t_ns;
  const double weight = 1.0 - std::exp(-dt_s / tau_s_);
  value_.valence += weight * (sample.valence - value_.valence);
  value_.arousal += weight * (sample.arousal - value_.arousal);
  return value_;
}

}  // namespace vita::face_net
