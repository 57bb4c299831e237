#include <vita_audio/biquad.hpp>

#include <cmath>

namespace vita::audio {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

Biquad Biquad::high_pass(double rate, double hz, double q) {
  const double w = 2.0 * kPi * hz / rate;
  const double alpha = std::sin(w) / (2.0 * q);
  const double cw = std::cos(w);
  const double a0 = 1.0 + alpha;
  Biquad f;
  f.b0_ = (1.0 + cw) / 2.0 / a0;
  f.b1_ = -(1.0 + cw) / a0;
  f.b2_ = f.b0_;
  f.a1_ = -2.0 * cw / a0;
  f.a2_ = (1.0 - alpha) / a0;
  return f;
}

Biquad Biquad::low_pass(double rate, double hz, double q) {
  const double w = 2.0 * kPi * hz / rate;
  const double alpha = std::sin(w) / (2.0 * q);
  const double cw = std::cos(w);
  const double a0 = 1.0 + alpha;
  Biquad f;
  f.b0_ = (1.0 - cw) / 2.0 / a0;
  f.b1_ = (1.0 - cw) / a0;
  f.b2_ = f.b0_;
  f.a1_ = -2.0 * cw / a0;
  f.a2_ = (1.0 - alpha) / a0;
  return f;
}

}  // namespace vita::audio
