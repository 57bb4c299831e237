#include <vita_audio/biquad.hpp>

#include <cmath>

namespace vita::audio {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

// The two RBJ designs differ only in the numerator: (1 + cos w) / 2 and -(1 + cos w) for the
// high-pass, (1 - cos w) / 2 and (1 - cos w) for the low-pass.
Biquad Biquad::design(double rate, double hz, double q, bool high) {
  const double w = 2.0 * kPi * hz / rate;
  const double alpha = std::sin(w) / (2.0 * q);
  const double cw = std::cos(w);
  const double a0 = 1.0 + alpha;
  const double edge = high ? 1.0 + cw : 1.0 - cw;
  Biquad f;
  f.b0_ = edge / 2.0 / a0;
  f.b1_ = (high ? -edge : edge) / a0;
  f.b2_ = f.b0_;
  f.a1_ = -2.0 * cw / a0;
  f.a2_ = (1.0 - alpha) / a0;
  return f;
}

Biquad Biquad::high_pass(double rate, double hz, double q) { return design(rate, hz, q, true); }
Biquad Biquad::low_pass(double rate, double hz, double q) { return design(rate, hz, q, false); }

}  // namespace vita::audio
