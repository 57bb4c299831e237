// What every actuator of a robot that speaks with its own voice shares, whatever its API: the
// parameters a robot file gives them (address, timeout, what a failed line does, the speech
// rate a line's duration is estimated with), the name-to-name mappings of VITA's emotions and
// gestures, and one line's reports: `playback_start` and `playback_end` on `events` (the echo
// gate's signal, as actuator.speaker publishes them), then `spoken`, the session protocol's
// "the line has been said" (docs/session-protocol.md), or a stop of the pipeline.
#pragma once

#include <vita/vita.hpp>
#include <vita_http/client.hpp>
#include <vita_robot_http/url.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <map>
#include <string>
#include <string_view>

namespace vita::robot_http {

// What a line the robot could not say does (`on_failure`).
enum class OnFailure {
  skip,  // report it spoken, with the error: the session tree ends the session as robot_failed
  stop,  // ask the host to stop the pipeline, with the error as the reason
};

struct CommonParams {
  std::string url;
  std::chrono::milliseconds timeout{5000};
  OnFailure on_failure = OnFailure::skip;
  double chars_per_second = 12;
  bool stop_on_barge_in = true;  // on_barge_in = "stop"; "ignore": only a `stop` stops a line
};

// Declares url (with `default_url`; "" makes it required), timeout_ms, on_failure,
// chars_per_second and on_barge_in, and the ports: inputs `utterance` and `control` (optional),
// outputs `events` and `spoken`.
void declare_common(Contract& c, const std::string& default_url);
CommonParams read_common(const Params& p);

// Why a `control` event stops the line being said, as actuator.speaker records it ({label, data,
// source, handled_after_ms}), or null when it does not: a `barge_in` with on_barge_in =
// "ignore", or another label.
nlohmann::json stop_cause(const Message& control, const CommonParams& params);

// A table of VITA names (an emotion, a gesture) to the robot's names, read from parameter
// `key`: every value must be a string; ConfigError names the entry otherwise.
std::map<std::string, std::string> read_name_map(const Params& p, const std::string& key);

// How long the robot takes to say `text` at `chars_per_second` (characters, not bytes), at
// least half a second: the duration-estimate fallback and the slack of every deadline.
std::chrono::milliseconds estimate_duration(std::string_view text, double chars_per_second);

// One line from the tree, from its playback_start to its spoken.
class Line {
 public:
  // Publishes `playback_start` on `events`, data {utterance, text, kind}.
  Line(Context& ctx, const msg::Utterance& u, std::string utterance_id);

  const std::string& id() const { return id_; }
  const std::string& text() const { return text_; }
  double elapsed_s() const;

  // The line was said: playback_end, then spoken; `extra` is added to both events' data
  // (how the end was known, interrupted, warnings).
  void said(const nlohmann::json& extra = nlohmann::json::object());
  // The line could not be said: an error in the log, playback_end with the error, then what
  // `on_failure` says: spoken with `error` (skip), or request_stop (stop).
  void failed(const std::string& robot, const std::string& error, OnFailure on_failure);
  // The pipeline began to stop mid-line: said, with interrupted and stopped set.
  void stopped(nlohmann::json extra = nlohmann::json::object());
  // A `control` event stopped the line (`cause`, from stop_cause): said, with interrupted and
  // barge_in set, as actuator.speaker reports a stopped line.
  void interrupted(const nlohmann::json& cause, nlohmann::json extra = nlohmann::json::object());
  // A call to `path` got no answer: stopped() when the stop cancelled it, failed() otherwise.
  void not_answered(const std::string& robot, const std::string& path, const http::Response& r, OnFailure on_failure);

 private:
  nlohmann::json data(const nlohmann::json& extra) const;
  void publish(const std::string& port, const std::string& label, const nlohmann::json& data);

  Context& ctx_;
  std::string id_, text_, kind_;
  std::chrono::steady_clock::time_point start_;
};

// Logs `what` once per node and key (an emotion with no image, a gesture with no mapping), so
// that a whole session's log says it once, not at every line.
class WarnOnce {
 public:
  void operator()(Context& ctx, const std::string& key, const std::string& what);

 private:
  std::map<std::string, bool> said_;
};

}  // namespace vita::robot_http
