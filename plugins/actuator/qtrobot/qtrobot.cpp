// actuator.qtrobot: a QTrobot says the coach's lines with its own voice and talking face,
// shows the line's emotion and plays its gesture, over ROS 1 as the robot runs it.
#include "robot_link.hpp"

#include <vita/vita.hpp>

#include <algorithm>
#include <chrono>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

using namespace qtrobot;

Clock::time_point after(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
}

std::string seconds_text(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

std::map<std::string, std::string> name_map(const json& table, const std::string& key) {
  std::map<std::string, std::string> out;
  for (const auto& [vita_name, qt] : table.items()) {
    if (!qt.is_string() || qt.get<std::string>().empty())
      throw vita::ConfigError(key, "'" + vita_name + "' must map to a QT name (a non-empty string, e.g. \"QT/happy\")");
    out[vita_name] = qt.get<std::string>();
  }
  return out;
}

class QTrobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.qtrobot", vita::Kind::actuator,
                     "A QTrobot over ROS 1: says each line with talkText or speech/say, shows its emotion, plays its "
                     "gesture");
    c.input("utterance", "utterance", "Lines for the robot to say (tree/say)");
    c.output("spoken", "event",
             "label \"spoken\" when the robot's speech service has answered, data {text, kind, seconds}; with "
             "error when the line could not be said");
    c.output("events", "event",
             "playback_start before the speech call and playback_end after it, data {utterance, index, text, "
             "seconds}: the echo gate's signal (the robot speaks with its own voice)");
    c.output("status", "event",
             "what happened to the robot's link: ros_master_lost, ros_master_back, robot_unavailable, robot_back, "
             "gesture_unknown (wire it to the session's log to keep it in the record)");
    c.param("master_uri", vita::ParamType::string, "The ROS master; \"\": $ROS_MASTER_URI, else http://localhost:11311")
        .def("");
    c.param("ros_ip", vita::ParamType::string,
            "This PC's address as the robot's PC reaches it (ROS_IP); \"\": $ROS_IP or roscpp's guess")
        .def("");
    c.param("master_wait_s", vita::ParamType::number, "How long to wait for the master at start")
        .def(10.0)
        .range(0.1, 600.0);
    c.param("speech", vita::ParamType::string,
            "talk_text: /qt_robot/behavior/talkText (speech with the talking face); say: /qt_robot/speech/say")
        .def("talk_text")
        .one_of({"talk_text", "say"});
    c.param("voice", vita::ParamType::string,
            "robot: the robot's own TTS says the text (the only voice supported; see the README)")
        .def("robot")
        .one_of({"robot"});
    c.param("language", vita::ParamType::string,
            "speech/config's language at start (e.g. \"en-US\"); \"\" leaves the robot's configuration as it is")
        .def("");
    c.param("pitch", vita::ParamType::integer, "speech/config's pitch (with language)").def(100).range(0, 32767);
    c.param("speed", vita::ParamType::integer, "speech/config's speed (with language)").def(100).range(0, 32767);
    c.param("emotions", vita::ParamType::table, "VITA emotion -> QT emotion (e.g. happy = \"QT/happy\")")
        .def(json::object());
    c.param("gestures", vita::ParamType::table, "VITA gesture -> QT gesture (e.g. wave = \"QT/hi\")")
        .def(json::object());
    c.param("hold_s", vita::ParamType::number,
            "How long a line waits for a lost robot or master (retrying) before it is reported unsaid")
        .def(90.0)
        .range(0.0, 3600.0);
    c.param("retry_interval_s", vita::ParamType::number, "Time between tries while the robot is away")
        .def(1.0)
        .range(0.05, 60.0);
    c.param("connect_wait_s", vita::ParamType::number,
            "At start, how long to wait for the robot's emotion and gesture subscribers and its speech service")
        .def(5.0)
        .range(0.0, 600.0);
    return c;
  }

  void configure(const vita::Params& p) override {
    options_.master_uri = p.get<std::string>("master_uri");
    options_.ip = p.get<std::string>("ros_ip");
    options_.wait_s = p.get<double>("master_wait_s");
    speech_service_ = p.get<std::string>("speech") == "say" ? kSay : kTalkText;
    language_ = p.get<std::string>("language");
    pitch_ = p.get<int>("pitch");
    speed_ = p.get<int>("speed");
    emotions_ = name_map(p.raw().at("emotions"), "emotions");
    gestures_ = name_map(p.raw().at("gestures"), "gestures");
    hold_s_ = p.get<double>("hold_s");
    retry_interval_s_ = p.get<double>("retry_interval_s");
    connect_wait_s_ = p.get<double>("connect_wait_s");
    // A missing master is the lab's setup, not a passing fault: the pipeline does not start,
    // and the error names the URI.
    try {
      node_ = vita::ros::Node::join(options_);
    } catch (const std::exception& e) {
      throw vita::ConfigError("master_uri", e.what());
    }
  }

  void start(vita::Context& ctx) override {
    listener_ = node_->listen([this](const vita::ros::MasterChange& change) {
      std::lock_guard lock(changes_mutex_);
      changes_.push_back(change);
    });
    link_ = std::make_unique<RobotLink>(*node_);
    wait_for_robot(ctx);
    configure_speech(ctx);
    check_gestures(ctx);
    timer_ = ctx.add_timer(std::chrono::milliseconds(100));
    ctx.log().info("QTrobot at {}: lines through {}", node_->master_uri(), speech_service_);
  }

  void on_timer(vita::Context& ctx, int) override { publish_master_changes(ctx); }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto u = vita::msg::Utterance::from_message(in.message);
    const std::string kind = u.meta.is_object() ? u.meta.value("kind", std::string()) : std::string();
    const int index = ++lines_;
    const json line = {{"utterance", index}, {"text", u.text}};
    // What was found at start goes out with the first line: the session's record opens at the
    // session's begin, after the nodes start, and would not see it earlier.
    for (auto& [label, data] : held_status_) publish_event(ctx, "status", label, std::move(data));
    held_status_.clear();
    publish_event(ctx, "events", "playback_start", line);
    // The face and the arms go first: the robot shows them while it speaks (topics do not wait).
    if (const auto qt = qt_name(u.emotion, emotions_, "emotion", ctx)) link_->show_emotion(*qt);
    if (const auto qt = qt_name(u.gesture, gestures_, "gesture", ctx)) link_->play_gesture(*qt);
    const auto started = Clock::now();
    std::string error;
    if (!u.text.empty()) error = say(ctx, u.text);
    const double seconds = seconds_since(started);
    json played = line;
    played["seconds"] = seconds;
    publish_event(ctx, "events", "playback_end", played);
    json done = {{"text", u.text}, {"kind", kind}, {"seconds", seconds}};
    if (!error.empty()) done["error"] = error;
    publish_event(ctx, "spoken", "spoken", done);
  }

  void stop(vita::Context& ctx) override {
    publish_master_changes(ctx);
    link_.reset();
    if (node_) node_->unlisten(listener_);
    node_.reset();
  }

  ~QTrobot() override {
    link_.reset();
    if (node_) node_->unlisten(listener_);
  }

 private:
  void publish_event(vita::Context& ctx, const char* port, const std::string& label, json data) {
    vita::msg::Event e;
    e.label = label;
    e.data = std::move(data);
    ctx.publish(port, e.to_message());
  }

  // Master changes come from the watchdog's thread; they are published here, on the node's.
  void publish_master_changes(vita::Context& ctx) {
    std::vector<vita::ros::MasterChange> changes;
    {
      std::lock_guard lock(changes_mutex_);
      changes.swap(changes_);
    }
    for (const auto& c : changes) {
      if (c.up) {
        ctx.log().warn("the ROS master at {} answers again (away {:.1f} s)", c.master_uri, c.down_s);
        publish_event(ctx, "status", "ros_master_back", {{"master_uri", c.master_uri}, {"down_s", c.down_s}});
      } else {
        ctx.log().warn("lost the ROS master at {}; lines wait for it (at most {} s each) and are retried", c.master_uri,
                       hold_s_);
        publish_event(ctx, "status", "ros_master_lost", {{"master_uri", c.master_uri}});
      }
    }
  }

  std::optional<std::string> qt_name(const std::string& name, const std::map<std::string, std::string>& names,
                                     const char* what, vita::Context& ctx) {
    if (name.empty()) return std::nullopt;
    const auto qt = names.find(name);
    if (qt != names.end()) return qt->second;
    // Said once per name: an unmapped name is the robot file's gap, not a fault of each line.
    if (unmapped_.insert(std::string(what) + ":" + name).second)
      ctx.log().warn("no QT {} for \"{}\" in the robot file's {}s table: the robot shows none", what, name, what);
    return std::nullopt;
  }

  // Says one line; "" when said, else why not. While the robot or the master is away the line
  // is held and retried every retry_interval_s for at most hold_s.
  std::string say(vita::Context& ctx, const std::string& text) {
    const auto first_try = Clock::now();
    const auto deadline = after(hold_s_);
    bool reported = false;
    for (;;) {
      std::string why;
      const auto result = speak_once(ctx, text, why);
      if (result == CallResult::interrupted) return "the pipeline stopped while the robot was saying the line";
      // The robot is there and refused: retrying could say it twice.
      if (result == CallResult::refused) return speech_service_ + " answered status false";
      if (result == CallResult::said) {
        if (reported) {
          ctx.log().warn("the robot's {} answers again (after {:.1f} s)", speech_service_, seconds_since(first_try));
          publish_event(ctx, "status", "robot_back",
                        {{"service", speech_service_}, {"waited_s", seconds_since(first_try)}});
        }
        return "";
      }
      if (!reported) {
        reported = true;
        ctx.log().warn("the robot's {} is not answering ({}); the line waits for it at most {} s", speech_service_, why,
                       hold_s_);
        publish_event(ctx, "status", "robot_unavailable",
                      {{"service", speech_service_}, {"master_uri", node_->master_uri()}, {"error", why}});
      }
      const auto next = after(retry_interval_s_);
      if (next > deadline)
        return speech_service_ + " did not answer within hold_s = " + seconds_text(hold_s_) + " s: " + why;
      while (Clock::now() < next) {
        publish_master_changes(ctx);
        if (ctx.stopping()) return "the pipeline stopped while the line waited for the robot";
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
  }

  // One call on a thread of its own: roscpp's call has no timeout, and the node's thread keeps
  // watching the master and the pipeline's stop meanwhile. A stop drops the connection, which
  // ends the call.
  CallResult speak_once(vita::Context& ctx, const std::string& text, std::string& why) {
    if (!link_->service_exists(speech_service_)) {
      why = node_->master_up() ? "no " + speech_service_ + " service on the master at " + node_->master_uri()
                               : "the ROS master at " + node_->master_uri() + " is not answering";
      return CallResult::failed;
    }
    std::promise<CallResult> answered;
    auto result = answered.get_future();
    std::thread worker([&] { answered.set_value(link_->speak(speech_service_, text)); });
    bool interrupted = false;
    while (result.wait_for(std::chrono::milliseconds(5)) != std::future_status::ready) {
      publish_master_changes(ctx);
      if (!interrupted && ctx.stopping()) {
        interrupted = true;
        link_->interrupt();
      }
    }
    worker.join();
    const auto r = result.get();
    if (r == CallResult::failed) why = "the call to " + speech_service_ + " broke off (the robot's node went away?)";
    return r;
  }

  void wait_for_robot(vita::Context& ctx) {
    const auto deadline = after(connect_wait_s_);
    // Messages published before the robot's subscribers connect are lost, so the first line's
    // emotion would be: wait for them here, bounded.
    while (Clock::now() < deadline && (!link_->topics_connected() || !link_->service_exists(speech_service_)))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!link_->topics_connected())
      ctx.log().warn("nothing subscribes to {} and {} yet (waited {} s): is the QTrobot's software running?",
                     kEmotionTopic, kGestureTopic, connect_wait_s_);
    if (!link_->service_exists(speech_service_))
      ctx.log().warn("no {} service yet (waited {} s); each line waits for it at most hold_s = {} s", speech_service_,
                     connect_wait_s_, hold_s_);
  }

  void configure_speech(vita::Context& ctx) {
    if (language_.empty()) return;
    if (!link_->configure_speech(language_, pitch_, speed_))
      ctx.log().warn("{} did not take language {}, pitch {}, speed {}: the robot speaks with its own configuration",
                     kSpeechConfig, language_, pitch_, speed_);
  }

  // The robot's gestures are its own recordings; a mapped name it does not have would be a
  // silent no-op on the robot, so it is a warning (and a status event) now.
  void check_gestures(vita::Context& ctx) {
    const auto list = link_->gesture_list();
    if (!list) {
      ctx.log().info("no {} service: the mapped gestures are not checked", kGestureList);
      return;
    }
    const std::set<std::string> known(list->begin(), list->end());
    for (const auto& [vita_name, qt] : gestures_) {
      if (known.count(qt)) continue;
      ctx.log().warn("gesture \"{}\" maps to \"{}\", which the robot's gesture_list does not have", vita_name, qt);
      held_status_.push_back({"gesture_unknown", {{"gesture", vita_name}, {"qt_name", qt}}});
    }
  }

  vita::ros::MasterOptions options_;
  std::string speech_service_ = kTalkText;
  std::string language_;
  int pitch_ = 100, speed_ = 100;
  std::map<std::string, std::string> emotions_, gestures_;
  double hold_s_ = 90.0, retry_interval_s_ = 1.0, connect_wait_s_ = 5.0;

  std::shared_ptr<vita::ros::Node> node_;
  int listener_ = 0;
  int timer_ = 0;
  std::unique_ptr<RobotLink> link_;
  std::set<std::string> unmapped_;
  std::vector<std::pair<std::string, json>> held_status_;
  int lines_ = 0;

  std::mutex changes_mutex_;
  std::vector<vita::ros::MasterChange> changes_;
};

}  // namespace

VITA_PLUGIN(QTrobot)
