#include <vita_robot_http/robot_line.hpp>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <stdexcept>

namespace vita::robot_http {

void declare_common(Contract& c, const std::string& default_url) {
  c.input("utterance", "utterance", "Lines for the robot to say (tree/say)");
  c.optional_input("control", "event",
                   "barge_in (the coachee started speaking over the robot: stop the line, per on_barge_in) or stop "
                   "(stop the line at once)");
  c.output("events", "event",
           "playback_start before a line and playback_end after it, data {utterance, text, kind, seconds, ...}: "
           "the echo gate's signal");
  c.output("spoken", "event", "label \"spoken\" once per line, data {text, kind, ...}; error when not said");
  auto& url = c.param("url", ParamType::string, "The robot's address, http://HOST[:PORT]");
  if (!default_url.empty()) url.def(default_url);
  c.param("timeout_ms", ParamType::integer,
          "How long one call may take, and how long past a line's estimated duration its end may come")
      .def(5000)
      .range(100, 600000);
  c.param("on_failure", ParamType::string,
          "A line the robot did not say: skip (report it spoken with the error) or stop (stop the pipeline)")
      .def("skip")
      .one_of({"skip", "stop"});
  c.param("chars_per_second", ParamType::number,
          "Speech rate a line's duration is estimated with (deadlines, the estimate fallback); low errs long")
      .def(12.0)
      .range(1, 100);
  c.param("on_barge_in", vita::ParamType::string,
          "What a barge_in on `control` does to the line being said: stop (the robot's stop call) or ignore")
      .def("stop")
      .one_of({"stop", "ignore"});
}

CommonParams read_common(const Params& p) {
  CommonParams c;
  c.url = p.get<std::string>("url");
  c.timeout = std::chrono::milliseconds(p.get<std::int64_t>("timeout_ms"));
  c.on_failure = p.get<std::string>("on_failure") == "stop" ? OnFailure::stop : OnFailure::skip;
  c.chars_per_second = p.get<double>("chars_per_second");
  c.stop_on_barge_in = p.get<std::string>("on_barge_in") == "stop";
  return c;
}

nlohmann::json stop_cause(const Message& control, const CommonParams& params) {
  const auto e = msg::Event::from_message(control);
  if (e.label != "stop" && !(e.label == "barge_in" && params.stop_on_barge_in)) return nullptr;
  // From the control event's publication to the line's stop: the robot node's share of the
  // barge-in latency (the robot's own stop is not in it).
  return {{"label", e.label},
          {"data", e.data},
          {"source", control.header.source},
          {"handled_after_ms", static_cast<double>(steady_now_ns() - control.header.steady_ns) / 1e6}};
}

std::map<std::string, std::string> read_name_map(const Params& p, const std::string& key) {
  std::map<std::string, std::string> out;
  const auto& table = p.at(key);
  if (!table.is_object()) throw ConfigError(key, key + ": expected a table of names, got " + table.dump());
  for (const auto& [name, value] : table.items()) {
    if (!value.is_string())
      throw ConfigError(key, key + "." + name + ": expected the robot's name for it (a string), got " + value.dump());
    out[name] = value.get<std::string>();
  }
  return out;
}

std::chrono::milliseconds estimate_duration(std::string_view text, double chars_per_second) {
  // Characters, not bytes: continuation bytes of UTF-8 (10xxxxxx) are not counted.
  const auto chars =
      std::count_if(text.begin(), text.end(), [](char ch) { return (static_cast<unsigned char>(ch) & 0xC0) != 0x80; });
  const double ms = 1000.0 * static_cast<double>(chars) / chars_per_second;
  return std::chrono::milliseconds(std::max<std::int64_t>(500, static_cast<std::int64_t>(ms)));
}

Line::Line(Context& ctx, const msg::Utterance& u, std::string utterance_id)
    : ctx_(ctx),
      id_(std::move(utterance_id)),
      text_(u.text),
      kind_(u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string()),
      start_(std::chrono::steady_clock::now()) {
  publish("events", "playback_start", {{"utterance", id_}, {"text", text_}, {"kind", kind_}});
}

double Line::elapsed_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

nlohmann::json Line::data(const nlohmann::json& extra) const {
  // `interrupted` always, as actuator.speaker reports it: a listener need not know the robot.
  nlohmann::json d = {
      {"utterance", id_}, {"text", text_}, {"kind", kind_}, {"seconds", elapsed_s()}, {"interrupted", false}};
  if (extra.is_object() && !extra.empty()) d.update(extra);
  return d;
}

void Line::publish(const std::string& port, const std::string& label, const nlohmann::json& data) {
  msg::Event e;
  e.label = label;
  e.data = data;
  ctx_.publish(port, e.to_message());
}

void Line::said(const nlohmann::json& extra) {
  const auto d = data(extra);
  publish("events", "playback_end", d);
  publish("spoken", "spoken", d);
}

void Line::failed(const std::string& robot, const std::string& error, OnFailure on_failure) {
  ctx_.log().error("{}: line {} not said: {}", robot, id_, error);
  const auto d = data({{"error", error}});
  // The robot may have said part of it: the echo gate opens again either way.
  publish("events", "playback_end", d);
  if (on_failure == OnFailure::stop) ctx_.request_stop(robot + ": " + error);
  else publish("spoken", "spoken", d);
}

void Line::stopped(nlohmann::json extra) {
  extra["interrupted"] = true;
  extra["stopped"] = true;
  said(extra);
}

void Line::interrupted(const nlohmann::json& cause, nlohmann::json extra) {
  extra["interrupted"] = true;
  extra["barge_in"] = cause;
  said(extra);
}

void Line::not_answered(const std::string& robot, const std::string& path, const http::Response& r,
                        OnFailure on_failure) {
  if (r.failure == http::Failure::cancelled) stopped();
  else failed(robot, path + ": " + r.describe(), on_failure);
}

void WarnOnce::operator()(Context& ctx, const std::string& key, const std::string& what) {
  if (said_[key]) return;
  said_[key] = true;
  ctx.log().warn("{}", what);
}

}  // namespace vita::robot_http
