// actuator.furhat: the robot's lines said by a Furhat through its Remote API (port 54321).
// At start, the robot's gestures (GET /furhat/gestures) are checked against the mapping. Each
// line: attend the coachee (POST /furhat/attend?user=CLOSEST), the emotion's and the gesture's
// Furhat gestures (POST /furhat/gesture?name=...), then the text with blocking=true
// (POST /furhat/say?text=...&blocking=true), whose reply comes when Furhat has said it: that
// reply is the line's `spoken`. The blocking say waits on a thread of its own (AsyncCall), so
// that a barge-in on `control` is heard meanwhile: it stops the line (POST /furhat/say/stop).
// See README.md for the mapping.
#include <vita/vita.hpp>
#include <vita_http/client.hpp>
#include <vita_robot_http/async_call.hpp>
#include <vita_robot_http/robot_line.hpp>
#include <vita_robot_http/url.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace {

namespace rh = vita::robot_http;
namespace http = vita::http;
using nlohmann::json;

// The Remote API answers with a Status, {"success": bool, "message": string}: success false
// is a refusal even under HTTP 200.
std::string refusal(const http::Response& r) {
  if (!r.ok()) return r.describe();
  const json status = json::parse(r.body, nullptr, false);
  if (!status.is_object() || !status.contains("success") || status["success"] != false) return {};
  const auto message = status.value("message", std::string());
  return "Furhat answered success: false" + (message.empty() ? std::string() : ": " + message);
}

class Furhat final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.furhat", vita::Kind::actuator,
                     "Says lines on a Furhat (Remote API), with its gestures for VITA's emotions and gestures");
    rh::declare_common(c, "http://127.0.0.1:54321");
    c.output("status", "event",
             "gesture_unknown at the first line, data {gesture or emotion, furhat_name}: a mapped gesture the "
             "robot's list (GET /furhat/gestures) does not have (wire it to the session's log to keep it in the "
             "record)");
    c.param("attend", vita::ParamType::string,
            "Whom Furhat looks at as each line begins (/furhat/attend user=...); \"\": no call")
        .def("CLOSEST")
        .one_of({"", "CLOSEST", "OTHER", "RANDOM"});
    c.param("emotions", vita::ParamType::table,
            "Emotion -> the Furhat gesture that shows it (/furhat/gesture name); \"\": none")
        .def(json::object());
    c.param("gestures", vita::ParamType::table,
            "Gesture -> the Furhat gesture made for it (/furhat/gesture name); \"\": none")
        .def(json::object());
    return c;
  }

  void configure(const vita::Params& p) override {
    common_ = rh::read_common(p);
    try {
      url_ = rh::parse_url(common_.url, 54321);  // the Remote API's port, when the URL names none
    } catch (const std::invalid_argument& e) {
      throw vita::ConfigError("url", std::string("url: ") + e.what());
    }
    attend_ = p.get<std::string>("attend");
    emotions_ = rh::read_name_map(p, "emotions");
    gestures_ = rh::read_name_map(p, "gestures");
  }

  void start(vita::Context& ctx) override { check_gestures(ctx); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "control") return control(ctx, in.message);
    queue_.push_back(vita::msg::Utterance::from_message(in.message));
    next(ctx);
  }

  void on_timer(vita::Context& ctx, int) override {
    if (stop_call_ && stop_call_->done()) {
      if (const auto& r = stop_call_->response(); r.failure != http::Failure::cancelled) {
        if (const auto refused = refusal(r); !refused.empty()) {
          ctx.log().warn("/furhat/say/stop: {}: the robot may still be saying the stopped line", refused);
          abort_next_ = true;  // the next say aborts it
        }
      }
      stop_call_.reset();
    }
    if (say_ && (say_->done() || ctx.stopping())) finish_line(ctx);
    std::erase_if(retired_, [](const auto& call) { return call->done(); });
    next(ctx);
    if (!line_ && !stop_call_ && queue_.empty() && timer_) {
      ctx.cancel_timer(timer_);
      timer_ = 0;
    }
  }

  void stop(vita::Context&) override {
    if (line_) line_->stopped();
    line_.reset();
    say_.reset();
    stop_call_.reset();
  }

 private:
  // Starts the next queued line when none is being said (and a stop call has ended, so that
  // the robot gets the stop before the next line). A line that fails before its say is
  // reported at once and the one after it starts.
  void next(vita::Context& ctx) {
    while (!line_ && !stop_call_ && !queue_.empty() && !ctx.stopping()) {
      const auto u = std::move(queue_.front());
      queue_.pop_front();
      begin_line(ctx, u);
    }
  }

  void begin_line(vita::Context& ctx, const vita::msg::Utterance& u) {
    char id[32];
    std::snprintf(id, sizeof id, "-%04u", ++count_);
    auto line = std::make_unique<rh::Line>(ctx, u, ctx.node_id() + id);
    // What was found at start goes out with the first line: the session's record opens at the
    // session's begin, after the nodes start, and would not see it earlier.
    for (auto& [label, data] : held_status_) publish(ctx, "status", label, std::move(data));
    held_status_.clear();
    warnings_.clear();

    // Attention and expressions first; a robot that does not answer one of them will not say
    // the line either, so the line fails there.
    const auto expression = [&](const std::string& call) {
      const auto r = post(ctx, call, common_.timeout);
      if (r.failure != http::Failure::none) {
        line->not_answered("furhat", call.substr(0, call.find('?')), r, common_.on_failure);
        return false;
      }
      if (const auto refused = refusal(r); !refused.empty()) {
        ctx.log().warn("{}: {}", call, refused);
        warnings_.push_back(call + ": " + refused);
      }
      return true;
    };
    if (!attend_.empty() && !expression("/furhat/attend?user=" + attend_)) return;
    for (const auto& [what, name, map] :
         {std::tuple{"emotion", u.emotion, &emotions_}, std::tuple{"gesture", u.gesture, &gestures_}}) {
      if (name.empty()) continue;
      const auto it = map->find(name);
      if (it == map->end()) {
        warn_(ctx, std::string(what) + ":" + name,
              "no Furhat gesture for " + std::string(what) + " '" + name + "' in " + what + "s: none made");
        continue;
      }
      if (it->second.empty()) continue;  // mapped to nothing on purpose
      // Not blocking: the face moves while the line is said.
      if (!expression("/furhat/gesture?name=" + rh::query_escape(it->second) + "&blocking=false")) return;
    }

    // A blocking say answers when the line has been said, so it may take the line's length
    // and then the usual timeout. After a stop the robot did not confirm, abort=true ends
    // what it may still be saying.
    http::Request say;
    say.url = url_.text() + "/furhat/say?text=" + rh::query_escape(u.text) + "&blocking=true" +
              (abort_next_ ? "&abort=true" : "");
    say.timeout = rh::estimate_duration(u.text, common_.chars_per_second) + common_.timeout;
    abort_next_ = false;
    say_ = std::make_unique<rh::AsyncCall>(std::move(say), ctx.stop_token());
    line_ = std::move(line);
    if (!timer_) timer_ = ctx.add_timer(kPoll);
  }

  void finish_line(vita::Context& ctx) {
    auto line = std::move(line_);
    const auto say = std::move(say_);
    if (ctx.stopping()) return line->stopped();
    const auto& r = say->response();
    if (r.failure != http::Failure::none) return line->not_answered("furhat", "/furhat/say", r, common_.on_failure);
    if (const auto refused = refusal(r); !refused.empty())
      return line->failed("furhat", "/furhat/say: " + refused, common_.on_failure);
    json extra = {{"completion", "blocking_say"}};
    if (!warnings_.empty()) extra["warnings"] = warnings_;
    line->said(extra);
  }

  // A barge-in (or a stop) ends the line being said at once: the robot is told to stop on a
  // connection of its own, and the line is reported without waiting for its answer, so a robot
  // that does not answer holds up nothing. Lines queued behind it are not said either, as
  // actuator.speaker drops them.
  void control(vita::Context& ctx, const vita::Message& m) {
    if (!line_) return;  // nothing is being said
    const auto cause = rh::stop_cause(m, common_);
    if (cause.is_null()) return;
    say_->cancel();
    retired_.push_back(std::move(say_));  // joined once its thread has seen the cancel
    http::Request stop;
    stop.url = url_.text() + "/furhat/say/stop";
    stop.timeout = common_.timeout;
    stop_call_ = std::make_unique<rh::AsyncCall>(std::move(stop), ctx.stop_token());
    ctx.log().info("line {} stopped: {}", line_->id(), cause["label"].get<std::string>());
    json extra = json::object();
    if (!warnings_.empty()) extra["warnings"] = warnings_;
    auto line = std::move(line_);
    line->interrupted(cause, extra);
    while (!queue_.empty()) {
      char id[32];
      std::snprintf(id, sizeof id, "-%04u", ++count_);
      rh::Line(ctx, queue_.front(), ctx.node_id() + id).interrupted(cause);
      queue_.pop_front();
    }
  }

  // Warns about each mapped gesture the robot's list does not have (a typo, another robot's
  // gesture): a warning now and a gesture_unknown status event with the first line. A robot
  // that does not list its gestures (an older Remote API skill) is not checked.
  void check_gestures(vita::Context& ctx) {
    http::Request list;
    list.method = "GET";
    list.url = url_.text() + "/furhat/gestures";
    list.timeout = common_.timeout;
    const auto r = http_.send(list, {}, ctx.stop_token());
    const json names = r.ok() ? json::parse(r.body, nullptr, false) : json();
    if (!names.is_array()) {
      ctx.log().warn("/furhat/gestures: {}: the gesture list is not checked",
                     r.ok() ? "not a list of gestures" : r.describe());
      return;
    }
    std::set<std::string> known;
    for (const auto& g : names)
      if (g.is_object() && g.contains("name") && g["name"].is_string()) known.insert(g["name"].get<std::string>());
    for (const auto& [what, map] : {std::pair{"emotion", &emotions_}, std::pair{"gesture", &gestures_}}) {
      for (const auto& [vita_name, furhat_name] : *map) {
        if (furhat_name.empty() || known.count(furhat_name)) continue;
        ctx.log().warn("{} \"{}\" maps to \"{}\", which the robot's gesture list does not have", what, vita_name,
                       furhat_name);
        held_status_.push_back({"gesture_unknown", {{what, vita_name}, {"furhat_name", furhat_name}}});
      }
    }
  }

  static void publish(vita::Context& ctx, const std::string& port, const std::string& label, json data) {
    vita::msg::Event e;
    e.label = label;
    e.data = std::move(data);
    ctx.publish(port, e.to_message());
  }

  http::Response post(vita::Context& ctx, const std::string& call, std::chrono::milliseconds timeout) {
    http::Request req;
    req.url = url_.text() + call;
    req.timeout = timeout;
    return http_.send(req, {}, ctx.stop_token());
  }

  // How often a line being said is looked at: a blocking say's answer, a stop call's.
  static constexpr std::chrono::milliseconds kPoll{10};

  rh::CommonParams common_;
  rh::Url url_;
  std::string attend_;
  std::map<std::string, std::string> emotions_, gestures_;
  http::Client http_{rh::http_options()};
  rh::WarnOnce warn_;
  unsigned count_ = 0;

  std::deque<vita::msg::Utterance> queue_;               // lines waiting for the one being said
  std::unique_ptr<rh::Line> line_;                       // the line being said, if any
  std::unique_ptr<rh::AsyncCall> say_;                   // its blocking say
  std::unique_ptr<rh::AsyncCall> stop_call_;             // a stop the robot has not answered yet
  std::vector<std::unique_ptr<rh::AsyncCall>> retired_;  // cancelled says, until their threads end
  std::vector<std::string> warnings_;                    // the line's refused expressions
  std::vector<std::pair<std::string, json>> held_status_;
  bool abort_next_ = false;
  int timer_ = 0;
};

}  // namespace

VITA_PLUGIN(Furhat)
