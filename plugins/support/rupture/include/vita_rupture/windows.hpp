// Pre-processing as the paper did it: rows resampled to one per second, then sliding windows
// (10 s, 3 s overlap by default). docs/rupture.md, "Pre-processing", gives every rule.
#pragma once

#include "vita_rupture/data.hpp"

#include <Eigen/Core>

#include <cstddef>
#include <string>
#include <vector>

namespace vita::rupture {

// A recording at 1 s: second i covers [start_s + i, start_s + i + 1).
struct Seconds {
  std::string recording, subject;
  long long start_s = 0;                  // floor of the first row's time
  Eigen::MatrixXd audio;                  // seconds x 25: the mean of the second's rows that have audio
  Eigen::MatrixXd face;                   // seconds x 35: likewise; zeros where the modality is missing
  std::vector<char> covered;              // 0: no row fell in this second (a gap)
  std::vector<char> has_audio, has_face;  // 0: no row of this second had that modality
  std::vector<int> label;                 // 1 when any row of the second is 1

  std::size_t size() const { return covered.size(); }
};

Seconds resample(const Recording& recording);

struct WindowOptions {
  int length_s = 10;       // the paper's 10 s
  int overlap_s = 3;       // the paper's 3 s, so a new window every 7 s
  int min_positive_s = 1;  // a window is 1 when at least this many of its seconds are 1

  int stride_s() const { return length_s - overlap_s; }
  // Throws std::invalid_argument naming the option: length >= 1, 0 <= overlap < length,
  // 1 <= min_positive <= length.
  void check() const;
};

// How many windows a run of `seconds` contiguous covered seconds gives: 0 when shorter than
// a window, else (seconds - length) / stride + 1 (the seconds after the last window are left).
std::size_t window_count(std::size_t seconds, const WindowOptions& options);

// One window, the unit the models are trained on.
struct Window {
  Eigen::MatrixXd audio;  // length_s x 25, rows = seconds; zeros when !has_audio
  Eigen::MatrixXd face;   // length_s x 35; zeros when !has_face
  std::string subject, recording;
  double start_s = 0;  // the time of its first second
  int label = 0;
  bool has_audio = true, has_face = true;  // false: fewer than half its seconds had it
};

// The windows of one resampled recording: laid out from the start of each run of covered
// seconds (a window never spans a gap). A modality present in at least half of a window's
// seconds fills its missing seconds from the nearest second that has it (the earlier one on
// a tie); otherwise the window lacks it (has_* false, zeros).
std::vector<Window> make_windows(const Seconds& seconds, const WindowOptions& options = {});
// resample + make_windows for every recording, in order.
std::vector<Window> make_windows(const std::vector<Recording>& recordings, const WindowOptions& options = {});

enum class Inputs { audio, face, both };

// The windows `which` as a model takes them (T x 25 audio, T x 35 face, or T x 60 with a step's
// audio then face values for early fusion). Throws std::out_of_range on a bad index.
std::vector<Eigen::MatrixXd> sequences(const std::vector<Window>& windows, const std::vector<std::size_t>& which,
                                       Inputs inputs);

std::vector<int> labels_of(const std::vector<Window>& windows);
std::vector<std::string> subjects_of(const std::vector<Window>& windows);

}  // namespace vita::rupture
