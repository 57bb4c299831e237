// The node of a robot that speaks with its own voice over an HTTP API (actuator.misty,
// actuator.furhat): its lines one at a time, in order, each followed on a timer instead of in
// a blocking call, so that a barge-in on `control` is heard while a line is said. A barge-in
// (or a `stop`) sends the robot's stop call on a thread of its own and reports the line at
// once, as actuator.speaker reports a stopped line; the lines queued behind it are reported
// stopped too. The next line waits for the stop call's answer (at most timeout_ms), so that the
// robot gets the stop first, and learns from unconfirmed_stop() that the robot may still be
// saying the stopped line.
#pragma once

#include <vita/vita.hpp>
#include <vita_http/client.hpp>
#include <vita_robot_http/async_call.hpp>
#include <vita_robot_http/robot_line.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <deque>
#include <memory>
#include <string>
#include <utility>

namespace vita::robot_http {

class SpeakingRobot : public Node {
 public:
  void on_message(Context& ctx, const Input& in) override;
  void on_timer(Context& ctx, int timer_id) override;
  void stop(Context& ctx) override;

 protected:
  explicit SpeakingRobot(std::string robot) : robot_(std::move(robot)) {}

  // Starts saying a line (its expressions, then the say). True when the robot is saying it
  // and follow() will end it; false when it has been reported already (a call failed).
  virtual bool begin(Context& ctx, Line& line, const msg::Utterance& u) = 0;
  // Looks at the line being said, and reports it once it has ended: true then.
  virtual bool follow(Context& ctx, Line& line) = 0;
  // What the line's reports add (the expressions' warnings, how its end was known).
  virtual nlohmann::json extra() const = 0;
  // The robot's stop call, and why its answer is no confirmation ("" when it is one).
  virtual http::Request stop_request() const = 0;
  virtual std::string refusal_of(const http::Response& r) const = 0;
  // The line being said was stopped: drop what waits for its end.
  virtual void interrupted() {}

  // True once after a stop the robot did not confirm: the next line should end what the
  // robot may still be saying.
  bool unconfirmed_stop() { return std::exchange(unconfirmed_stop_, false); }

  CommonParams common_;  // the subclass's configure reads it

 private:
  void next(Context& ctx);
  void control(Context& ctx, const Message& m);
  std::string next_id(Context& ctx);

  // How often a line being said is looked at: its end, the stop call's answer. Half of it is
  // added to a line's end on average (the echo gate, the turn's start); 5 ms is 200 cheap looks
  // a second, and only while a line is said.
  static constexpr std::chrono::milliseconds kPoll{5};

  std::string robot_;
  std::deque<msg::Utterance> queue_;      // lines waiting for the one being said
  std::unique_ptr<Line> line_;            // the line being said, if any
  std::unique_ptr<AsyncCall> stop_call_;  // a stop the robot has not answered yet
  bool unconfirmed_stop_ = false;
  int timer_ = 0;
  unsigned count_ = 0;
};

}  // namespace vita::robot_http
