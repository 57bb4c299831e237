// actuator.furhat: the robot's lines said by a Furhat through its Remote API (port 54321).
// Each line: attend the coachee (POST /furhat/attend?user=CLOSEST), the emotion's and the
// gesture's Furhat gestures (POST /furhat/gesture?name=...), then the text with blocking=true
// (POST /furhat/say?text=...&blocking=true), whose reply comes when Furhat has said it: that
// reply is the line's `spoken`. See README.md for the mapping.
#include <vita/vita.hpp>
#include <vita_http/client.hpp>
#include <vita_robot_http/robot_line.hpp>
#include <vita_robot_http/url.hpp>

#include <nlohmann/json.hpp>

#include <cstdio>
#include <map>
#include <string>
#include <tuple>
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

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto u = vita::msg::Utterance::from_message(in.message);
    char id[32];
    std::snprintf(id, sizeof id, "-%04u", ++count_);
    rh::Line line(ctx, u, ctx.node_id() + id);
    std::vector<std::string> warnings;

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
        warnings.push_back(call + ": " + refused);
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
    // and then the usual timeout.
    const auto call = "/furhat/say?text=" + rh::query_escape(u.text) + "&blocking=true";
    const auto r = post(ctx, call, rh::estimate_duration(u.text, common_.chars_per_second) + common_.timeout);
    if (r.failure != http::Failure::none) return line.not_answered("furhat", "/furhat/say", r, common_.on_failure);
    if (const auto refused = refusal(r); !refused.empty())
      return line.failed("furhat", "/furhat/say: " + refused, common_.on_failure);
    json extra = {{"completion", "blocking_say"}};
    if (!warnings.empty()) extra["warnings"] = warnings;
    line.said(extra);
  }

 private:
  http::Response post(vita::Context& ctx, const std::string& call, std::chrono::milliseconds timeout) {
    http::Request req;
    req.url = url_.text() + call;
    req.timeout = timeout;
    return http_.send(req, {}, ctx.stop_token());
  }

  rh::CommonParams common_;
  rh::Url url_;
  std::string attend_;
  std::map<std::string, std::string> emotions_, gestures_;
  http::Client http_{rh::http_options()};
  rh::WarnOnce warn_;
  unsigned count_ = 0;
};

}  // namespace

VITA_PLUGIN(Furhat)
