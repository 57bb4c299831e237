// A second-order IIR section (RBJ audio-EQ cookbook), direct form I in double precision.
#pragma once

namespace vita::audio {

class Biquad {
 public:
  static Biquad high_pass(double rate, double hz, double q = 0.70710678118654752);
  static Biquad low_pass(double rate, double hz, double q = 0.70710678118654752);

  double step(double x) {
    const double y = b0_ * x + b1_ * x1_ + b2_ * x2_ - a1_ * y1_ - a2_ * y2_;
    x2_ = x1_;
    x1_ = x;
    y2_ = y1_;
    y1_ = y;
    return y;
  }
  void reset() { x1_ = x2_ = y1_ = y2_ = 0.0; }

 private:
  static Biquad design(double rate, double hz, double q, bool high);

  double b0_ = 1, b1_ = 0, b2_ = 0, a1_ = 0, a2_ = 0;
  double x1_ = 0, x2_ = 0, y1_ = 0, y2_ = 0;
};

}  // namespace vita::audio
