// actuator.qtrobot: a QTrobot says the coach's lines with its own voice and talking face, or
// plays VITA's audio of them, shows the line's emotion and plays its gesture, over ROS 1 as the
// robot runs it.
#include "robot_link.hpp"

#include <vita/vita.hpp>
#include <vita_audio/sound_file.hpp>
#include <vita_audio/stream_marks.hpp>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <deque>
#include <filesystem>
#include <functional>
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
namespace fs = std::filesystem;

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

// One line's audio from the TTS node, as its chunks arrive (docs/messages.md's stream marks).
struct LineAudio {
  std::string id;
  int rate = 0, channels = 1;
  std::vector<float> samples;  // interleaved
  json said;                   // the end mark's {text, kind}
  bool ended = false;
  double seconds() const { return rate > 0 ? static_cast<double>(samples.size()) / channels / rate : 0.0; }
};

// A line from tree/say waiting for its audio (voice = "vita").
struct WaitingLine {
  vita::msg::Utterance utterance;
  Clock::time_point since;
};

// A call's end: said (error ""), or why not.
struct Outcome {
  CallResult result = CallResult::said;
  std::string error;
};

// The run's files are told apart from another run's in a shared folder by start time and pid.
std::string run_stamp() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%dT%H%M%SZ", &utc);
  return std::string("vita-") + text + "-" + std::to_string(::getpid());
}

class QTrobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.qtrobot", vita::Kind::actuator,
                     "A QTrobot over ROS 1: says each line with talkText or speech/say, or plays VITA's audio of it "
                     "with audio/play; shows its emotion, plays its gesture");
    c.input("utterance", "utterance", "Lines for the robot to say (tree/say)");
    c.optional_input("audio", "audio",
                     "voice = vita: the TTS node's audio of each line of `utterance` (voice/audio), one utterance per "
                     "line, ended by its end mark, in the lines' order");
    c.output("spoken", "event",
             "label \"spoken\" when the robot's speech (or audio/play) service has answered, data {text, kind, "
             "seconds}; with error when the line could not be said");
    c.output("events", "event",
             "playback_start before the speech (or audio/play) call and playback_end after it, data {utterance, "
             "text, seconds}: the echo gate's signal (the robot's PC plays the sound, VITA has no reference)");
    c.output("status", "event",
             "what happened to the robot's link: ros_master_lost, ros_master_back, robot_unavailable, robot_back, "
             "gesture_unknown, audio_play_failed, no_audio (wire it to the session's log to keep it in the record)");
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
            "robot: the robot's own TTS says the text; vita: the robot plays VITA's TTS audio of it (`audio`) with "
            "audio/play; none: only the emotion and the gesture (another node plays the voice)")
        .def("robot")
        .one_of({"robot", "vita", "none"});
    c.param("audio_dir", vita::ParamType::path,
            "voice = vita: where each line's WAV file is written, a folder the robot's qt_robot_interface reads")
        .def("{records}/voice/qtrobot");
    c.param("robot_audio_dir", vita::ParamType::string,
            "voice = vita: audio_dir as the robot's PC sees it (audio/play's filepath); \"\": the same path")
        .def("");
    c.param("keep_audio", vita::ParamType::boolean,
            "voice = vita: keep each line's WAV file (false: removed when its audio/play call has answered)")
        .def(true);
    c.param("on_audio_failure", vita::ParamType::string,
            "voice = vita, a line the robot did not play (audio/play answered status false or not in time, or no "
            "audio came): robot_voice says it with the robot's TTS; error reports it unsaid (the session ends)")
        .def("robot_voice")
        .one_of({"robot_voice", "error"});
    c.param("audio_wait_s", vita::ParamType::number,
            "voice = vita: how much longer than the line's audio audio/play may take, and how long a line waits "
            "for audio from the TTS, before the line counts as not played")
        .def(10.0)
        .range(0.1, 600.0);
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
    voice_ = p.get<std::string>("voice");
    audio_dir_ = p.get<std::string>("audio_dir");
    robot_audio_dir_ = p.get<std::string>("robot_audio_dir");
    keep_audio_ = p.get<bool>("keep_audio");
    audio_failure_says_ = p.get<std::string>("on_audio_failure") == "robot_voice";
    audio_wait_s_ = p.get<double>("audio_wait_s");
    if (voice_ == "vita") {
      if (audio_dir_.empty()) throw vita::ConfigError("audio_dir", "voice = \"vita\" needs a folder for the WAV files");
      std::error_code ec;
      fs::create_directories(audio_dir_, ec);
      if (ec) throw vita::ConfigError("audio_dir", "cannot create " + audio_dir_.string() + ": " + ec.message());
      audio_dir_ = fs::absolute(audio_dir_);
      if (robot_audio_dir_.empty()) robot_audio_dir_ = audio_dir_.string();
      stamp_ = run_stamp();
    }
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
    ctx.log().info("QTrobot at {}: lines through {}", node_->master_uri(), line_service());
  }

  void on_timer(vita::Context& ctx, int) override {
    publish_master_changes(ctx);
    give_up_waiting_lines(ctx);
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "audio") {
      take_audio(in.message);
      play_ready_lines(ctx);
      return;
    }
    auto u = vita::msg::Utterance::from_message(in.message);
    if (voice_ != "vita") {
      perform(ctx, u, nullptr);
      return;
    }
    waiting_.push_back({std::move(u), Clock::now()});
    play_ready_lines(ctx);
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
  // The service each line goes through ("" with voice = none).
  std::string line_service() const {
    if (voice_ == "vita") return kAudioPlay;
    return voice_ == "none" ? "" : speech_service_;
  }

  // Adds a chunk to the line it belongs to; a chunk naming another utterance ends the one
  // before, should its end mark have been lost.
  void take_audio(const vita::Message& m) {
    const auto chunk = vita::msg::AudioChunk::from_message(m);
    const auto mark = vita::audio::read_mark(m);
    last_audio_ = Clock::now();
    if (!audio_.empty() && !audio_.back().ended && !mark.utterance.empty() && mark.utterance != audio_.back().id)
      audio_.back().ended = true;
    if (audio_.empty() || audio_.back().ended) {
      if (chunk.frames() == 0 && !mark.end) return;
      audio_.push_back({mark.utterance, chunk.rate, chunk.channels, {}, json(), false});
    }
    auto& line = audio_.back();
    if (chunk.frames() > 0) {
      line.rate = chunk.rate;
      line.channels = chunk.channels;
    }
    line.samples.insert(line.samples.end(), chunk.samples.begin(), chunk.samples.end());
    if (mark.end) {
      line.ended = true;
      line.said = vita::audio::read_line(m);
    }
  }

  // Pairs the waiting lines with their audio, in order, and plays them.
  void play_ready_lines(vita::Context& ctx) {
    while (!audio_.empty() && audio_.front().ended) {
      // The audio of a line given up on (it came after audio_wait_s) belongs to no line now.
      const std::string text = audio_.front().said.is_object() ? audio_.front().said.value("text", "") : "";
      if (!given_up_.empty() && text == given_up_.front()) {
        ctx.log().warn("the TTS's audio of \"{}\" came after the line was given up on: dropped", text);
        given_up_.pop_front();
        audio_.pop_front();
        continue;
      }
      if (waiting_.empty()) return;
      const LineAudio audio = std::move(audio_.front());
      audio_.pop_front();
      const auto line = std::move(waiting_.front());
      waiting_.pop_front();
      if (audio.said.is_object() && text != line.utterance.text)
        ctx.log().warn("the TTS's audio says \"{}\" for the line \"{}\": is `audio` wired to the TTS of tree/say?",
                       text, line.utterance.text);
      perform(ctx, line.utterance, &audio);
    }
  }

  // A line whose audio has not begun to come within audio_wait_s (and nothing else comes from
  // the TTS meanwhile) is not waited for any longer: on_audio_failure says what happens.
  void give_up_waiting_lines(vita::Context& ctx) {
    if (voice_ != "vita" || waiting_.empty()) return;
    const bool audio_under_way = !audio_.empty() && !audio_.back().ended;
    const auto quiet_since = std::max(waiting_.front().since, last_audio_);
    if (audio_under_way || seconds_since(quiet_since) < audio_wait_s_) return;
    const auto line = std::move(waiting_.front());
    waiting_.pop_front();
    given_up_.push_back(line.utterance.text);
    perform(ctx, line.utterance, nullptr);
  }

  // One line: the echo gate's start, the face and the arms, the voice, the gate's end, spoken.
  void perform(vita::Context& ctx, const vita::msg::Utterance& u, const LineAudio* audio) {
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
    if (voice_ == "vita") error = play(ctx, u.text, audio);
    else if (voice_ == "robot" && !u.text.empty()) error = say(ctx, u.text);
    const double seconds = seconds_since(started);
    json played = line;
    played["seconds"] = seconds;
    publish_event(ctx, "events", "playback_end", played);
    json done = {{"text", u.text}, {"kind", kind}, {"seconds", seconds}};
    if (!error.empty()) done["error"] = error;
    publish_event(ctx, "spoken", "spoken", done);
  }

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

  // Says one line with the robot's TTS; "" when said, else why not.
  std::string say(vita::Context& ctx, const std::string& text) {
    return call_held(
               ctx, speech_service_, [&] { return link_->speak(speech_service_, text); }, 0.0)
        .error;
  }

  // Has the robot play the line's audio: written as a WAV file into audio_dir (under a hidden
  // name first, renamed when complete, so the robot never reads half a file), played with
  // audio/play; "" when played (or said instead, per on_audio_failure), else why not.
  std::string play(vita::Context& ctx, const std::string& text, const LineAudio* audio) {
    if (!audio)
      return audio_failed(ctx, text, "no_audio",
                          "no audio of the line came from the TTS on `audio` within audio_wait_s = " +
                              seconds_text(audio_wait_s_) + " s",
                          "");
    if (audio->samples.empty()) return "";  // an empty line: nothing to play
    const std::string name = stamp_ + "-" + std::to_string(++files_) + ".wav";
    const fs::path file = audio_dir_ / name;
    try {
      const fs::path part = audio_dir_ / ("." + name);
      vita::audio::SoundFileWriter writer(part, audio->rate, audio->channels);
      writer.write(audio->samples.data(), audio->samples.size() / static_cast<std::size_t>(audio->channels));
      writer.close();
      fs::rename(part, file);
    } catch (const std::exception& e) {
      return audio_failed(ctx, text, "audio_play_failed", std::string("cannot write the line's audio: ") + e.what(),
                          file.string());
    }
    const auto o = call_held(
        ctx, kAudioPlay, [&] { return link_->play_audio(name, robot_audio_dir_); }, audio->seconds() + audio_wait_s_);
    if (!keep_audio_) {
      std::error_code ignored;  // a file the robot's side removed is not an error
      fs::remove(file, ignored);
    }
    if (o.result == CallResult::refused || o.result == CallResult::timed_out)
      return audio_failed(ctx, text, "audio_play_failed", o.error, file.string());
    return o.error;
  }

  // A line the robot did not play: a warning and a status event, then what on_audio_failure
  // says (the robot's own voice, or the error).
  std::string audio_failed(vita::Context& ctx, const std::string& text, const char* label, const std::string& why,
                           const std::string& file) {
    ctx.log().warn("{}{}", why, audio_failure_says_ ? "; the robot says the line with its own voice" : "");
    publish_event(
        ctx, "status", label,
        {{"error", why}, {"file", file}, {"text", text}, {"said_by", audio_failure_says_ ? "robot_voice" : ""}});
    if (!audio_failure_says_) return why;
    return text.empty() ? "" : say(ctx, text);
  }

  // One line's call of `service`. While the robot or the master is away the line is held and
  // retried every retry_interval_s for at most hold_s. `timeout_s` (0: none) bounds a call the
  // robot has taken but not answered.
  Outcome call_held(vita::Context& ctx, const std::string& service, const std::function<CallResult()>& call,
                    double timeout_s) {
    const auto first_try = Clock::now();
    const auto deadline = after(hold_s_);
    bool reported = false;
    for (;;) {
      std::string why;
      const auto result = call_once(ctx, service, call, timeout_s, why);
      if (result == CallResult::interrupted)
        return {result, "the pipeline stopped while the robot was saying the line"};
      // The robot is there and refused, or took the call and did not answer: retrying could
      // say it twice.
      if (result == CallResult::refused) return {result, service + " answered status false"};
      if (result == CallResult::timed_out)
        return {result, service + " did not answer within " + seconds_text(timeout_s) +
                            " s (the line's audio plus audio_wait_s)"};
      if (result == CallResult::said) {
        if (reported) {
          ctx.log().warn("the robot's {} answers again (after {:.1f} s)", service, seconds_since(first_try));
          publish_event(ctx, "status", "robot_back", {{"service", service}, {"waited_s", seconds_since(first_try)}});
        }
        return {result, ""};
      }
      if (!reported) {
        reported = true;
        ctx.log().warn("the robot's {} is not answering ({}); the line waits for it at most {} s", service, why,
                       hold_s_);
        publish_event(ctx, "status", "robot_unavailable",
                      {{"service", service}, {"master_uri", node_->master_uri()}, {"error", why}});
      }
      const auto next = after(retry_interval_s_);
      if (next > deadline)
        return {result, service + " did not answer within hold_s = " + seconds_text(hold_s_) + " s: " + why};
      while (Clock::now() < next) {
        publish_master_changes(ctx);
        if (ctx.stopping())
          return {CallResult::interrupted, "the pipeline stopped while the line waited for the robot"};
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    }
  }

  // One call on a thread of its own: roscpp's call has no timeout, and the node's thread keeps
  // watching the master, the pipeline's stop and `timeout_s` meanwhile. A stop or a timeout
  // drops the connection, which ends the call.
  CallResult call_once(vita::Context& ctx, const std::string& service, const std::function<CallResult()>& call,
                       double timeout_s, std::string& why) {
    if (!link_->service_exists(service)) {
      why = node_->master_up() ? "no " + service + " service on the master at " + node_->master_uri()
                               : "the ROS master at " + node_->master_uri() + " is not answering";
      return CallResult::failed;
    }
    std::promise<CallResult> answered;
    auto result = answered.get_future();
    std::thread worker([&] { answered.set_value(call()); });
    const auto give_up = after(timeout_s);
    bool interrupted = false, timed_out = false;
    while (result.wait_for(std::chrono::milliseconds(5)) != std::future_status::ready) {
      publish_master_changes(ctx);
      if (interrupted) continue;
      timed_out = timeout_s > 0 && Clock::now() > give_up;
      if (ctx.stopping() || timed_out) {
        interrupted = true;
        link_->interrupt();
      }
    }
    worker.join();
    const auto r = result.get();
    if (timed_out) return CallResult::timed_out;
    if (r == CallResult::failed) why = "the call to " + service + " broke off (the robot's node went away?)";
    return r;
  }

  void wait_for_robot(vita::Context& ctx) {
    const auto deadline = after(connect_wait_s_);
    // Messages published before the robot's subscribers connect are lost, so the first line's
    // emotion would be: wait for them here, bounded.
    const std::string service = line_service();
    const auto service_there = [&] { return service.empty() || link_->service_exists(service); };
    while (Clock::now() < deadline && (!link_->topics_connected() || !service_there()))
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (!link_->topics_connected())
      ctx.log().warn("nothing subscribes to {} and {} yet (waited {} s): is the QTrobot's software running?",
                     kEmotionTopic, kGestureTopic, connect_wait_s_);
    if (!service_there())
      ctx.log().warn("no {} service yet (waited {} s); each line waits for it at most hold_s = {} s", service,
                     connect_wait_s_, hold_s_);
  }

  void configure_speech(vita::Context& ctx) {
    if (language_.empty() || voice_ == "none") return;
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
  std::string voice_ = "robot";
  fs::path audio_dir_;
  std::string robot_audio_dir_;
  bool keep_audio_ = true, audio_failure_says_ = true;
  double audio_wait_s_ = 10.0;
  std::string stamp_;
  int files_ = 0;
  std::deque<WaitingLine> waiting_;
  std::deque<LineAudio> audio_;
  std::deque<std::string> given_up_;  // texts of lines given up on for want of audio, in order
  Clock::time_point last_audio_ = Clock::now();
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
