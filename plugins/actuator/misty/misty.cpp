// actuator.misty: the robot's lines said by a Misty II through its REST API. Each line: the
// emotion's eye image (POST /api/images/display), the gesture's head and arm poses and sound
// (POST /api/head, /api/arms/set, /api/audio/play), then the text (POST /api/tts/speak with an
// UtteranceId); the line is spoken when Misty's TextToSpeechComplete event for that id comes
// over its WebSocket (ws://ROBOT/pubsub), or, without events, when its estimated duration has
// passed. The end is awaited on a timer, so that a barge-in on `control` is heard meanwhile: it
// stops the line (POST /api/tts/stop). See README.md for the mapping and why events are the
// default.
#include "event_socket.hpp"

#include <vita/vita.hpp>
#include <vita_http/client.hpp>
#include <vita_robot_http/robot_line.hpp>
#include <vita_robot_http/speaking_robot.hpp>
#include <vita_robot_http/url.hpp>

#include <nlohmann/json.hpp>

#include <cctype>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace {

namespace rh = vita::robot_http;
namespace http = vita::http;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// The documented fields of a call's body and their ranges (Misty's REST API reference).
struct FieldRange {
  const char* name;
  double lo, hi;
};
const std::vector<FieldRange> kHeadFields = {{"Pitch", -5, 5}, {"Roll", -5, 5}, {"Yaw", -5, 5}, {"Velocity", 0, 10}};
const std::vector<FieldRange> kArmFields = {
    {"LeftArmPosition", 0, 10}, {"RightArmPosition", 0, 10}, {"LeftArmVelocity", 0, 100}, {"RightArmVelocity", 0, 100}};

std::string range_text(double lo, double hi) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "[%g, %g]", lo, hi);
  return buf;
}

// A gesture's body for /api/head or /api/arms/set, checked against the documented fields.
json pose_body(const json& value, const std::string& key, const std::vector<FieldRange>& fields) {
  if (!value.is_object() || value.empty())
    throw vita::ConfigError("gestures", key + ": expected a table of " + fields[0].name + ", ..., got " + value.dump());
  for (const auto& [name, v] : value.items()) {
    const FieldRange* f = nullptr;
    for (const auto& candidate : fields)
      if (name == candidate.name) f = &candidate;
    if (!f) {
      std::string known;
      for (const auto& candidate : fields) known += std::string(known.empty() ? "" : ", ") + candidate.name;
      throw vita::ConfigError("gestures", key + "." + name + ": unknown field (known: " + known + ")");
    }
    if (!v.is_number() || v.get<double>() < f->lo || v.get<double>() > f->hi)
      throw vita::ConfigError(
          "gestures", key + "." + name + ": expected a number in " + range_text(f->lo, f->hi) + ", got " + v.dump());
  }
  return value;
}

struct Gesture {
  std::optional<json> head, arms, audio;  // the bodies of /api/head, /api/arms/set, /api/audio/play
};

Gesture read_gesture(const std::string& key, const json& value) {
  if (!value.is_object())
    throw vita::ConfigError("gestures", key + ": expected a table with head, arms, audio, got " + value.dump());
  Gesture g;
  for (const auto& [part, v] : value.items()) {
    if (part == "head") {
      g.head = pose_body(v, key + ".head", kHeadFields);
    } else if (part == "arms") {
      g.arms = pose_body(v, key + ".arms", kArmFields);
    } else if (part == "audio") {
      if (!v.is_string() || v.get<std::string>().empty())
        throw vita::ConfigError("gestures",
                                key + ".audio: expected the file name of a sound on the robot, got " + v.dump());
      g.audio = json{{"FileName", v.get<std::string>()}};
    } else if (part != "volume") {
      throw vita::ConfigError("gestures", key + "." + part + ": unknown key (known: head, arms, audio, volume)");
    }
  }
  if (value.contains("volume")) {
    const auto& v = value["volume"];
    if (!g.audio) throw vita::ConfigError("gestures", key + ".volume: a volume needs an audio file");
    if (!v.is_number_integer() || v.get<int>() < 0 || v.get<int>() > 100)
      throw vita::ConfigError("gestures", key + ".volume: expected an integer in [0, 100], got " + v.dump());
    (*g.audio)["Volume"] = v;
  }
  return g;
}

// A key of a Misty event in any case: the robot's WebSocket versions spell them differently
// ("utteranceId", "UtteranceId").
const json* field(const json& object, const std::string& name) {
  if (!object.is_object()) return nullptr;
  for (auto it = object.begin(); it != object.end(); ++it) {
    const auto& k = it.key();
    if (k.size() != name.size()) continue;
    bool same = true;
    for (std::size_t i = 0; i < k.size() && same; ++i)
      same = std::tolower(static_cast<unsigned char>(k[i])) == std::tolower(static_cast<unsigned char>(name[i]));
    if (same) return &*it;
  }
  return nullptr;
}

// Misty answers a command with {"result": ..., "status": "Success"} (sometimes in an array);
// another status is a refusal even under HTTP 200.
std::string refusal(const std::string& body) {
  const json reply = json::parse(body, nullptr, false);
  const json& r = reply.is_array() && !reply.empty() ? reply[0] : reply;
  const json* status = field(r, "status");
  if (!status || !status->is_string() || status->get<std::string>() == "Success") return {};
  const json* error = field(r, "error");
  return "Misty answered " + status->get<std::string>() +
         (error && error->is_string() ? ": " + error->get<std::string>() : std::string());
}

constexpr const char* kEventName = "VitaTextToSpeechComplete";

class Misty final : public rh::SpeakingRobot {
 public:
  Misty() : SpeakingRobot("Misty") {}

  static vita::Contract contract() {
    vita::Contract c("actuator.misty", vita::Kind::actuator,
                     "Says lines on a Misty II (REST API), with eye images and head and arm gestures");
    rh::declare_common(c, "");
    c.param("completion", vita::ParamType::string,
            "How a line's end is known: event (Misty's TextToSpeechComplete over its WebSocket) or estimate "
            "(the line's duration at chars_per_second)")
        .def("event")
        .one_of({"event", "estimate"});
    c.param("events_url", vita::ParamType::string,
            "Misty's WebSocket, ws://HOST[:PORT]/PATH; \"\": url's host, /pubsub")
        .def("");
    c.param("emotions", vita::ParamType::table, "Emotion -> the image Misty shows (/api/images/display FileName)")
        .def(json::object());
    c.param("gestures", vita::ParamType::table,
            "Gesture -> {head = {Pitch, Roll, Yaw, Velocity}, arms = {LeftArmPosition, ...}, audio = FILE, volume}")
        .def(json::object());
    return c;
  }

  void configure(const vita::Params& p) override {
    common_ = rh::read_common(p);
    try {
      url_ = rh::parse_url(common_.url);
    } catch (const std::invalid_argument& e) {
      throw vita::ConfigError("url", std::string("url: ") + e.what());
    }
    event_completion_ = p.get<std::string>("completion") == "event";
    const auto events_url = p.get<std::string>("events_url");
    if (events_url.empty()) {
      events_ = {url_.host, url_.port, "/pubsub"};
    } else {
      // ws:// is http:// for the parser: the same HOST[:PORT][/PATH].
      if (events_url.rfind("ws://", 0) != 0)
        throw vita::ConfigError("events_url", "events_url: \"" + events_url + "\": expected ws://HOST[:PORT]/PATH");
      try {
        events_ = rh::parse_url("http://" + events_url.substr(5));
      } catch (const std::invalid_argument& e) {
        throw vita::ConfigError("events_url", std::string("events_url: ") + e.what());
      }
      if (events_.path.empty()) events_.path = "/";
    }
    emotions_ = rh::read_name_map(p, "emotions");
    for (const auto& [name, value] : p.at("gestures").items())
      gestures_[name] = read_gesture("gestures." + name, value);
  }

  void start(vita::Context& ctx) override {
    if (!event_completion_) return;
    const json subscribe = {{"Operation", "subscribe"},
                            {"Type", "TextToSpeechComplete"},
                            {"DebounceMs", 0},
                            {"EventName", kEventName},
                            {"Message", ""}};
    socket_ = std::make_unique<vita_misty::EventSocket>(events_.host, events_.port, events_.path, subscribe.dump(),
                                                        common_.timeout);
    socket_->connect();
    if (!socket_->wait_open(common_.timeout, ctx.stop_token()))
      ctx.log().warn("Misty's events at ws://{}:{}{}: {}; lines end by their estimated duration until it answers",
                     events_.host, events_.port, events_.path, socket_->error());
  }

  void stop(vita::Context& ctx) override {
    SpeakingRobot::stop(ctx);
    socket_.reset();
  }

 private:
  bool begin(vita::Context& ctx, rh::Line& line, const vita::msg::Utterance& u) override {
    json extra = json::object();
    std::vector<std::string> warnings;

    // Expressions first, so the face and the body change as the line begins. A robot that
    // does not answer one of them will not say the line either: it fails there.
    const auto expression = [&](const std::string& path, const json& body) {
      const auto r = post(ctx, path, body);
      if (r.failure != http::Failure::none) {
        line.not_answered("misty", path, r, common_.on_failure);
        return false;
      }
      const auto refused = r.ok() ? refusal(r.body) : r.describe();
      if (!refused.empty()) {
        ctx.log().warn("{}: {}", path, refused);
        warnings.push_back(path + ": " + refused);
      }
      return true;
    };
    if (!u.emotion.empty()) {
      const auto it = emotions_.find(u.emotion);
      if (it == emotions_.end())
        warn_(ctx, "emotion:" + u.emotion, "no image for emotion '" + u.emotion + "' in emotions: the eyes stay");
      else if (!expression("/api/images/display", {{"FileName", it->second}})) return false;
    }
    if (!u.gesture.empty()) {
      const auto it = gestures_.find(u.gesture);
      if (it == gestures_.end()) {
        warn_(ctx, "gesture:" + u.gesture, "no mapping for gesture '" + u.gesture + "' in gestures: none made");
      } else {
        const Gesture& g = it->second;
        if (g.head && !expression("/api/head", *g.head)) return false;
        if (g.arms && !expression("/api/arms/set", *g.arms)) return false;
        if (g.audio && !expression("/api/audio/play", *g.audio)) return false;
      }
    }
    if (!warnings.empty()) extra["warnings"] = warnings;

    events_open_ = socket_ && socket_->state() == vita_misty::EventSocket::State::open;
    if (socket_) {
      socket_->clear();                       // completions of earlier lines that came late
      if (!events_open_) socket_->connect();  // lost: try again for the next line
    }
    speak_sent_ = Clock::now();
    // After a stop Misty did not confirm, Flush ends what she may still be saying.
    const bool flush = unconfirmed_stop();
    const auto r = post(ctx, "/api/tts/speak", {{"Text", u.text}, {"Flush", flush}, {"UtteranceId", line.id()}});
    if (r.failure != http::Failure::none) {
      line.not_answered("misty", "/api/tts/speak", r, common_.on_failure);
      return false;
    }
    if (const auto refused = r.ok() ? refusal(r.body) : r.describe(); !refused.empty()) {
      line.failed("misty", "/api/tts/speak: " + refused, common_.on_failure);
      return false;
    }

    estimate_ = rh::estimate_duration(u.text, common_.chars_per_second);
    if (!events_open_) {
      if (socket_)
        warn_(ctx, "events-down",
              "Misty's events unavailable (" + socket_->error() + "): lines end by their estimated duration");
      extra["completion"] = "estimate";
    }
    extra_ = std::move(extra);
    return true;
  }

  // Looks at the line being said: its TextToSpeechComplete, or the end of its estimate.
  bool follow(vita::Context& ctx, rh::Line& line) override {
    if (ctx.stopping()) {
      line.stopped(extra_);
      return true;
    }
    const auto now = Clock::now();
    while (events_open_) {
      const auto message = socket_->next(now, ctx.stop_token());  // what has come, without waiting
      if (!message) {
        if (socket_->state() == vita_misty::EventSocket::State::open) {
          if (now < speak_sent_ + estimate_ + common_.timeout) return false;
          const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(estimate_ + common_.timeout).count();
          line.failed("misty", "no TextToSpeechComplete for " + line.id() + " within " + std::to_string(ms) + " ms",
                      common_.on_failure);
          return true;
        }
        // The event server went away mid-line: the estimate ends it.
        warn_(ctx, "events-lost", "Misty's events lost (" + socket_->error() + "): lines end by their estimate");
        extra_["completion"] = "estimate";
        extra_["events_error"] = socket_->error();
        events_open_ = false;
        break;
      }
      const json event = json::parse(*message, nullptr, false);
      const json* body = field(event, "message");
      const json* utterance = body ? field(*body, "utteranceId") : nullptr;
      if (!utterance || !utterance->is_string() || utterance->get<std::string>() != line.id()) continue;
      const json* interrupted = field(*body, "interrupted");
      const json* error = field(*body, "error");
      extra_["completion"] = "event";
      extra_["interrupted"] = interrupted && interrupted->is_boolean() && interrupted->get<bool>();
      if (error && error->is_boolean() && error->get<bool>() && !extra_["interrupted"].get<bool>())
        line.failed("misty", "Misty's text to speech failed on " + line.id(), common_.on_failure);
      else line.said(extra_);
      return true;
    }
    if (now < speak_sent_ + estimate_) return false;
    line.said(extra_);
    return true;
  }

  json extra() const override { return extra_; }

  http::Request stop_request() const override {
    http::Request stop;
    stop.url = url_.text() + "/api/tts/stop";
    stop.headers = {{"Content-Type", "application/json"}};
    stop.body = "{}";
    stop.timeout = common_.timeout;
    return stop;
  }
  std::string refusal_of(const http::Response& r) const override { return r.ok() ? refusal(r.body) : r.describe(); }

  // A stopped line's end was not known: neither an event nor the estimate said it.
  void interrupted() override { extra_.erase("completion"); }

  http::Response post(vita::Context& ctx, const std::string& path, const json& body) {
    http::Request req;
    req.url = url_.text() + path;
    req.headers = {{"Content-Type", "application/json"}};
    req.body = body.dump();
    req.timeout = common_.timeout;
    return http_.send(req, {}, ctx.stop_token());
  }

  rh::Url url_, events_;
  bool event_completion_ = true;
  std::map<std::string, std::string> emotions_;
  std::map<std::string, Gesture> gestures_;
  http::Client http_{rh::http_options()};
  std::unique_ptr<vita_misty::EventSocket> socket_;
  rh::WarnOnce warn_;
  // The line being said, as it is followed: what its report adds, whether its end comes as an
  // event, when Misty took it, and how long it should take.
  json extra_ = json::object();
  bool events_open_ = false;
  Clock::time_point speak_sent_;
  std::chrono::milliseconds estimate_{0};
};

}  // namespace

VITA_PLUGIN(Misty)
