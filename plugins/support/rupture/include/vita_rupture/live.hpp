// The windows of a live stream (detector.rupture): per-second audio and face vectors as they
// come, cut into the same windows make_windows cuts a recording into. The same resampling and
// the same rules (a window never spans a gap; a modality in fewer than half of a window's
// seconds is missing, and fills its other seconds from the nearest one that has it), so a model
// sees live what it was trained on.
#pragma once
#include "vita_rupture/windows.hpp"

#include <Eigen/Core>
#include <string>
#include <vector>

namespace vita::rupture {

class LiveWindows {
 public:
  // `grace_s`: how long after a window's end the other modality is waited for, when one has
  // passed the end and the other has not (a camera that stopped, a face features node that is
  // late): then the window is cut without it.
  explicit LiveWindows(WindowOptions options = {}, double grace_s = 2.0, std::string subject = "",
                       std::string recording = "");

  // One vector at `t_s` (seconds, one clock for both modalities; per modality never earlier
  // than the last): 25 values in audio_names() order, or 35 in face_names() order. Returns the
  // windows this completes, in order (usually none or one). A vector for a second whose window
  // is already cut is dropped (counted by late()). std::invalid_argument for a wrong size or a
  // time going back.
  std::vector<Window> push_audio(double t_s, const Eigen::RowVectorXd& values);
  std::vector<Window> push_face(double t_s, const Eigen::RowVectorXd& values);
  // The end of both streams: the windows that the seconds so far fill, not yet cut.
  std::vector<Window> finish();

  std::size_t late() const { return late_; }
  const WindowOptions& options() const { return options_; }

 private:
  std::vector<Window> push(bool audio, double t_s, const Eigen::RowVectorXd& values);
  std::vector<Window> cut(bool at_end);

  WindowOptions options_;
  double grace_s_;
  std::string subject_, recording_;
  Recording rows_;  // the rows not yet behind every window to come, in time order
  double latest_audio_ = -1, latest_face_ = -1;
  bool started_ = false;
  long long next_from_ = 0;  // the first second of the next window
  std::size_t late_ = 0;
};

}  // namespace vita::rupture
