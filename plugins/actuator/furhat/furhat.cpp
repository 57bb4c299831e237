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
#include <vita_robot_http/speaking_robot.hpp>
#include <vita_robot_http/url.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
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

class Furhat final : public rh::SpeakingRobot {
 public:
  Furhat() : SpeakingRobot("Furhat") {}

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

  void stop(vita::Context& ctx) override {
    SpeakingRobot::stop(ctx);
    say_.reset();
  }

 private:
  bool begin(vita::Context& ctx, rh::Line& line, const vita::msg::Utterance& u) override {
    // What was found at start goes out with the first line: the session's record opens at the
    // session's begin, after the nodes start, and would not see it earlier.
    for (auto& [label, data] : held_status_) {
      vita::msg::Event e;
      e.label = label;
      e.data = std::move(data);
      ctx.publish("status", e.to_message());
    }
    held_status_.clear();
    warnings_.clear();
    std::erase_if(retired_, [](const auto& call) { return call->done(); });

    // Attention and expressions first; a robot that does not answer one of them will not say
    // the line either, so the line fails there.
    const auto expression = [&](const std::string& call) {
      const auto r = post(ctx, call, common_.timeout);
      if (r.failure != http::Failure::none) {
        line.not_answered("furhat", call.substr(0, call.find('?')), r, common_.on_failure);
        return false;
      }
      if (const auto refused = refusal(r); !refused.empty()) {
        ctx.log().warn("{}: {}", call, refused);
        warnings_.push_back(call + ": " + refused);
      }
      return true;
    };
    if (!attend_.empty() && !expression("/furhat/attend?user=" + attend_)) return false;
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
      if (!expression("/furhat/gesture?name=" + rh::query_escape(it->second) + "&blocking=false")) return false;
    }

    // A blocking say answers when the line has been said, so it may take the line's length
    // and then the usual timeout. After a stop the robot did not confirm, abort=true ends
    // what it may still be saying.
    http::Request say;
    say.url = url_.text() + "/furhat/say?text=" + rh::query_escape(u.text) + "&blocking=true" +
              (unconfirmed_stop() ? "&abort=true" : "");
    say.timeout = rh::estimate_duration(u.text, common_.chars_per_second) + common_.timeout;
    say_ = std::make_unique<rh::AsyncCall>(std::move(say), ctx.stop_token());
    return true;
  }

  bool follow(vita::Context& ctx, rh::Line& line) override {
    if (!say_->done() && !ctx.stopping()) return false;
    const auto say = std::move(say_);
    if (ctx.stopping()) {
      line.stopped(extra());
      return true;
    }
    const auto& r = say->response();
    if (r.failure != http::Failure::none) {
      line.not_answered("furhat", "/furhat/say", r, common_.on_failure);
    } else if (const auto refused = refusal(r); !refused.empty()) {
      line.failed("furhat", "/furhat/say: " + refused, common_.on_failure);
    } else {
      auto done = extra();
      done["completion"] = "blocking_say";
      line.said(done);
    }
    return true;
  }

  json extra() const override {
    json e = json::object();
    if (!warnings_.empty()) e["warnings"] = warnings_;
    return e;
  }

  http::Request stop_request() const override {
    http::Request stop;
    stop.url = url_.text() + "/furhat/say/stop";
    stop.timeout = common_.timeout;
    return stop;
  }
  std::string refusal_of(const http::Response& r) const override { return refusal(r); }

  // The blocking say ends here, not when the robot answers it; its thread is joined once it
  // has seen the cancel.
  void interrupted() override {
    say_->cancel();
    retired_.push_back(std::move(say_));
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

  http::Response post(vita::Context& ctx, const std::string& call, std::chrono::milliseconds timeout) {
    http::Request req;
    req.url = url_.text() + call;
    req.timeout = timeout;
    return http_.send(req, {}, ctx.stop_token());
  }

  rh::Url url_;
  std::string attend_;
  std::map<std::string, std::string> emotions_, gestures_;
  http::Client http_{rh::http_options()};
  rh::WarnOnce warn_;
  std::unique_ptr<rh::AsyncCall> say_;                   // the blocking say of the line being said
  std::vector<std::unique_ptr<rh::AsyncCall>> retired_;  // cancelled says, until their threads end
  std::vector<std::string> warnings_;                    // the line's refused expressions
  std::vector<std::pair<std::string, json>> held_status_;
};

}  // namespace

VITA_PLUGIN(Furhat)
