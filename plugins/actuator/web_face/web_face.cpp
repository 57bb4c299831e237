// actuator.web_face: the robot's face in a browser, on any screen (the robot's own, a
// tablet, a laptop). The node serves a page (its installed data) over HTTP and keeps every
// page in step over a WebSocket: each line's emotion and caption, the TTS's visemes, and when
// the line's audio starts and ends, so the page moves the mouth with the voice.
//
// The node's own state (which line is being said, when its audio began) lives on the node's
// thread, as every node's does; the server (face_server.hpp) runs on a thread of its own and
// only sends what the node hands it, so a slow browser never holds the pipeline.
#include "face_server.hpp"

#include <vita/vita.hpp>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <set>
#include <sstream>

namespace fs = std::filesystem;

namespace {

using nlohmann::json;

// The faces the page draws.
constexpr std::array<const char*, 6> kFaces = {"neutral", "happy", "sad", "surprised", "thinking", "listening"};

// VITA's vocabulary (what the exercises' [expression.*] tables and the session tree put in
// tree/say: docs/robots.md) on the page's faces. A robot file's `emotions` table overrides
// any of these and adds words.
json default_emotions() {
  json m = json::object();
  for (const char* face : kFaces) m[face] = face;
  m["calm"] = "neutral";
  m["curious"] = "listening";  // the questions: attentive, brows raised, eyes open
  m["serious"] = "thinking";   // the safety stop: brows drawn together, no smile
  return m;
}

// The page's files, read into memory at configure time: a missing file is a configure error,
// not a 404 in a browser nobody is watching.
struct PageFileSpec {
  const char* request_path;
  const char* file;
  const char* content_type;
};
constexpr std::array<PageFileSpec, 3> kPageFiles = {{
    {"/", "index.html", "text/html; charset=utf-8"},
    {"/face.js", "face.js", "text/javascript; charset=utf-8"},
    {"/face.css", "face.css", "text/css; charset=utf-8"},
}};

std::int64_t steady_now_ns() { return vita::steady_now_ns(); }

constexpr std::size_t kMaxLinesKept = 16;

// One line the robot says: its caption and face, and the speech (the TTS's utterance id,
// visemes and timing) that goes with it.
struct Line {
  std::string speech;  // the TTS's utterance id ("tts-3") once its timings came; "" before
  std::string text;
  std::int64_t utterance_wall_ns = 0;  // when tree/say published it (for the page's latency figures)
  std::int64_t arrived_steady_ns = 0;
  std::int64_t start_steady_ns = 0;  // when its mouth began to move (0: not yet)
  double end_s = 0;                  // the end of its last viseme, from start
};

class WebFace final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("actuator.web_face", vita::Kind::actuator,
                     "The robot's face in a browser: emotions, blinking, gaze and lip-sync over HTTP and WebSocket");
    c.optional_input("utterance", "utterance", "The robot's lines (tree/say): the face's emotion and the caption");
    c.optional_input("timings", "event",
                     "actuator.tts_flite's `phonemes` events: the visemes of each line, before its audio");
    c.optional_input("playback", "event",
                     "With audio = \"host\": actuator.speaker's playback_start / playback_end, which start and stop "
                     "the mouth");
    c.optional_input("gaze", "event", "Where the face looks: data {x, y}, each -1..1 (right and up are positive)");
    c.output("spoken", "event",
             "With audio = \"none\": label spoken when a line's mouth movement (or reading time) has ended");
    c.output("status", "event", "label listening at start, data {url, host, port}");
    c.param("host", vita::ParamType::string,
            "Address to listen on: 127.0.0.1 (this machine only), 0.0.0.0 (every interface: a tablet on the LAN)")
        .def("127.0.0.1");
    c.param("port", vita::ParamType::integer, "TCP port (0: a free one, logged and published on `status`)")
        .def(8090)
        .range(0, 65535);
    c.param("url_file", vita::ParamType::path, "Write the page's URL to this file once listening (\"\": none)").def("");
    c.param("page_dir", vita::ParamType::path,
            "Folder with index.html, face.js and face.css (\"\": the page installed with the plugin)")
        .def("");
    c.param("audio", vita::ParamType::string,
            "host: actuator.speaker plays each line on this machine and its events on `playback` start and end "
            "the mouth; none: no audio, the mouth starts with the timings and this node reports `spoken`")
        .def("none")
        .one_of({"host", "none"});
    c.param("audio_delay_ms", vita::ParamType::integer,
            "With audio = host: how long after playback_start the sound is heard (the sound card's own latency); "
            "the mouth's clock starts that much later")
        .def(0)
        .range(0, 60000);
    c.param("caption", vita::ParamType::string, "Show the line as text: auto (when audio = none), always, never")
        .def("auto")
        .one_of({"auto", "always", "never"});
    c.param("emotions", vita::ParamType::table,
            "VITA emotion -> face (neutral, happy, sad, surprised, thinking, listening), over the built-in map "
            "(README.md)")
        .def(json::object());
    c.param("idle_motion", vita::ParamType::boolean, "Blink and let the eyes wander while nothing steers the gaze")
        .def(true);
    c.param("timings_wait_ms", vita::ParamType::integer,
            "With audio = none: how long a line waits for its visemes before it is shown at reading pace")
        .def(1000)
        .range(0, 60000);
    c.param("words_per_minute", vita::ParamType::number,
            "With audio = none: the reading pace of a line that has no visemes")
        .def(160.0)
        .range(20, 1000);
    return c;
  }

  void configure(const vita::Params& p) override {
    host_ = p.get<std::string>("host");
    const auto port = p.get<int>("port");
    url_file_ = p.get<std::string>("url_file");
    audio_host_ = p.get<std::string>("audio") == "host";
    audio_delay_ns_ = p.get<std::int64_t>("audio_delay_ms") * 1'000'000;
    const auto caption = p.get<std::string>("caption");
    caption_ = caption == "always" || (caption == "auto" && !audio_host_);
    idle_motion_ = p.get<bool>("idle_motion");
    timings_wait_ns_ = p.get<std::int64_t>("timings_wait_ms") * 1'000'000;
    words_per_minute_ = p.get<double>("words_per_minute");

    emotions_ = default_emotions();
    for (const auto& [word, face] : p.at("emotions").items()) {
      if (!face.is_string() || std::find(kFaces.begin(), kFaces.end(), face.get<std::string>()) == kFaces.end())
        throw vita::ConfigError("emotions", "emotions." + word +
                                                ": expected one of neutral, happy, sad, surprised, "
                                                "thinking, listening, got " +
                                                face.dump());
      emotions_[word] = face;
    }

    fs::path dir = p.get<std::string>("page_dir");
    const bool installed = dir.empty();
    if (installed) dir = p.data_dir();
    std::map<std::string, vita_web_face::PageFile> files;
    for (const auto& f : kPageFiles) {
      const fs::path path = dir / f.file;
      std::ifstream in(path, std::ios::binary);
      if (dir.empty() || !in)
        throw vita::ConfigError(
            "page_dir",
            std::string("the page's ") + f.file + " is missing (looked for " +
                (dir.empty() ? std::string("it, but the host gave no data folder") : path.string()) +
                (installed ? "; the build copies it to the plugin's data folder, share/vita/actuator.web_face/" : "") +
                "); set page_dir to a folder with index.html, face.js and face.css");
      std::ostringstream body;
      body << in.rdbuf();
      files[f.request_path] = {f.content_type, body.str()};
    }

    try {
      server_ = std::make_unique<vita_web_face::FaceServer>(host_, static_cast<unsigned short>(port), std::move(files),
                                                            [this](const std::string& line) {
                                                              if (log_) log_->info("{}", line);
                                                            });
    } catch (const std::invalid_argument& e) {
      throw vita::ConfigError("host", e.what());
    } catch (const std::exception& e) {
      throw vita::ConfigError("port", e.what());
    }
  }

  void start(vita::Context& ctx) override {
    log_ = &ctx.log();
    url_ = "http://" + (host_.find(':') != std::string::npos ? "[" + host_ + "]" : host_) + ":" +
           std::to_string(server_->port()) + "/";
    publish_state(nullptr);
    server_->start();
    ctx.log().info("the face is at {}{}", url_,
                   host_ == "0.0.0.0" ? " (every interface: use this machine's address from another device)" : "");
    if (!url_file_.empty()) write_url_file();
    vita::msg::Event e;
    e.label = "listening";
    e.data = {{"url", url_}, {"host", host_}, {"port", server_->port()}};
    ctx.publish("status", e.to_message());
    // Without audio the face keeps the line's time itself: a line ends when its last viseme
    // does, and the next one's mouth starts then.
    if (!audio_host_) ctx.add_timer(std::chrono::milliseconds(10));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    if (in.port == "utterance") {
      on_utterance(ctx, vita::msg::Utterance::from_message(in.message));
    } else if (in.port == "timings") {
      on_timings(ctx, vita::msg::Event::from_message(in.message));
    } else if (in.port == "playback") {
      on_playback(vita::msg::Event::from_message(in.message));
    } else if (in.port == "gaze") {
      const auto e = vita::msg::Event::from_message(in.message);
      const double x = std::clamp(e.data.value("x", 0.0), -1.0, 1.0);
      const double y = std::clamp(e.data.value("y", 0.0), -1.0, 1.0);
      gaze_ = {{"x", x}, {"y", y}};
      publish_state({{"type", "gaze"}, {"x", x}, {"y", y}});
    }
  }

  void on_timer(vita::Context& ctx, int) override { advance(ctx); }

  void stop(vita::Context& ctx) override {
    if (server_) server_->stop();
    ctx.log().debug("the face's server has stopped");
    log_ = nullptr;
  }

 private:
  std::string face_for(const std::string& emotion) {
    if (emotion.empty()) return "neutral";
    if (const auto it = emotions_.find(emotion); it != emotions_.end()) return it->get<std::string>();
    if (warned_.insert(emotion).second && log_)
      log_->warn("emotion \"{}\" is not in the face's emotions map; showing neutral (add it to `emotions`)", emotion);
    return "neutral";
  }

  void on_utterance(vita::Context& ctx, const vita::msg::Utterance& u) {
    Line line;
    line.text = u.text;
    line.utterance_wall_ns = u.header.wall_ns;
    line.arrived_steady_ns = steady_now_ns();
    const auto face = face_for(u.emotion);
    ++line_count_;
    // The session's kind of line (greeting, closing, ...), for a page that styles by it.
    std::string kind;
    if (const auto k = u.meta.find("kind"); u.meta.is_object() && k != u.meta.end() && k->is_string()) kind = *k;
    line_ = {{"type", "line"},    {"n", line_count_},
             {"text", u.text},    {"emotion", face},
             {"from", u.emotion}, {"caption", caption_},
             {"kind", kind},      {"utterance_wall_ms", double(u.header.wall_ns) / 1e6}};
    lines_.push_back(std::move(line));
    // With audio the speaker's events retire lines; a line it never plays (an empty one) must
    // not be kept for ever.
    while (audio_host_ && lines_.size() > kMaxLinesKept) lines_.pop_front();
    publish_state(line_);
    if (!audio_host_) advance(ctx);
  }

  void on_timings(vita::Context& ctx, const vita::msg::Event& e) {
    if (e.label != "phonemes") return;
    const auto speech = e.data.value("utterance", std::string());
    if (speech.empty()) return;
    json visemes = json::array();
    double end_s = 0;
    if (const auto it = e.data.find("visemes"); it != e.data.end() && it->is_array()) {
      for (const auto& v : *it) {
        const double s = v.value("start_s", 0.0), t = v.value("end_s", 0.0);
        visemes.push_back(json::array({v.value("viseme", std::string("sil")), s, t}));
        end_s = std::max(end_s, t);
      }
    }
    // The speech belongs to the oldest line still without one (tree/say's lines and the TTS's
    // utterances come in the same order); timings without a line (no `utterance` wired) make one.
    Line* line = nullptr;
    for (auto& l : lines_)
      if (l.speech == speech) line = &l;
    if (!line) {
      for (auto& l : lines_)
        if (l.speech.empty() && l.start_steady_ns == 0) {
          line = &l;
          break;
        }
    }
    if (!line) {
      Line l;
      l.text = e.data.value("text", std::string());
      l.arrived_steady_ns = steady_now_ns();
      lines_.push_back(std::move(l));
      line = &lines_.back();
    }
    line->speech = speech;
    line->end_s = std::max(line->end_s, end_s);
    if (!speeches_.count(speech)) {
      // A speech whose end never came (a speaker that failed) must not be kept for ever.
      speech_order_.push_back(speech);
      while (speech_order_.size() > kMaxLinesKept) {
        speeches_.erase(speech_order_.front());
        speech_order_.pop_front();
      }
    }
    auto& known = speeches_[speech];
    for (auto& v : visemes) known.push_back(v);
    publish_state({{"type", "visemes"}, {"speech", speech}, {"visemes", std::move(visemes)}});
    if (!audio_host_) advance(ctx);
  }

  void on_playback(const vita::msg::Event& e) {
    const auto speech = e.data.value("utterance", std::string());
    if (e.label == "playback_start") {
      double wall_ms = 0;
      for (const auto& l : lines_)
        if (l.speech == speech) wall_ms = double(l.utterance_wall_ns) / 1e6;
      play(speech, wall_ms, audio_delay_ns_);
    } else if (e.label == "playback_end") {
      end_speech(speech, e.data.value("interrupted", false));
      lines_.erase(std::remove_if(lines_.begin(), lines_.end(), [&](const Line& l) { return l.speech == speech; }),
                   lines_.end());
    }
  }

  // Without audio: starts the oldest line when the one before has ended, and ends it when its
  // time is up, reporting `spoken` as a speaker would.
  void advance(vita::Context& ctx) {
    const auto now = steady_now_ns();
    while (!lines_.empty()) {
      auto& line = lines_.front();
      if (line.start_steady_ns == 0) {
        const bool waited = now - line.arrived_steady_ns >= timings_wait_ns_;
        if (line.speech.empty() && !waited) return;
        line.start_steady_ns = now;
        if (line.speech.empty()) {
          // No visemes came: the caption stays for the time it takes to read it.
          std::istringstream words(line.text);
          const auto n = std::distance(std::istream_iterator<std::string>(words), std::istream_iterator<std::string>());
          line.end_s = double(n) * 60.0 / words_per_minute_;
        } else {
          play(line.speech, double(line.utterance_wall_ns) / 1e6, 0);
        }
      }
      const double elapsed_s = double(now - line.start_steady_ns) / 1e9;
      if (elapsed_s < line.end_s) return;
      if (!line.speech.empty()) end_speech(line.speech, false);
      vita::msg::Event e;
      e.label = "spoken";
      e.data = {{"utterance", line.speech}, {"text", line.text}, {"seconds", elapsed_s}, {"interrupted", false}};
      lines_.pop_front();
      ctx.publish("spoken", e.to_message());
    }
  }

  // The speech's clock starts `delay_ns` from now: a page's clock reads negative until then.
  void play(const std::string& speech, double utterance_wall_ms, std::int64_t delay_ns) {
    playing_ = {{"speech", speech}, {"started_steady_ns", steady_now_ns() + delay_ns}};
    publish_state({{"type", "play"},
                   {"speech", speech},
                   {"elapsed_s", -double(delay_ns) / 1e9},
                   {"utterance_wall_ms", utterance_wall_ms}});
  }

  void end_speech(const std::string& speech, bool interrupted) {
    if (playing_.is_object() && playing_.value("speech", std::string()) == speech) playing_ = nullptr;
    speeches_.erase(speech);
    speech_order_.erase(std::remove(speech_order_.begin(), speech_order_.end(), speech), speech_order_.end());
    publish_state({{"type", "end"}, {"speech", speech}, {"interrupted", interrupted}});
  }

  // Hands the pages `message` and the state a page that connects later starts from.
  void publish_state(json message) {
    json speeches = json::object();
    for (const auto& [id, v] : speeches_) speeches[id] = v;
    json state = {{"config", {{"idle_motion", idle_motion_}, {"caption", caption_}}},
                  {"line", line_},
                  {"speeches", std::move(speeches)},
                  {"playing", playing_},
                  {"gaze", gaze_}};
    server_->publish(std::move(message), std::move(state));
  }

  void write_url_file() {
    // Written whole under another name and renamed, so a reader never sees half a URL.
    const fs::path tmp = url_file_ + ".tmp";
    {
      std::ofstream out(tmp, std::ios::trunc);
      out << url_ << "\n";
      if (!out) throw std::runtime_error("url_file: cannot write " + tmp.string());
    }
    std::error_code ec;
    fs::rename(tmp, url_file_, ec);
    if (ec) throw std::runtime_error("url_file: cannot write " + url_file_ + ": " + ec.message());
  }

  std::string host_, url_file_, url_;
  bool audio_host_ = false, caption_ = true, idle_motion_ = true;
  std::int64_t timings_wait_ns_ = 0, audio_delay_ns_ = 0;
  double words_per_minute_ = 160;
  json emotions_;
  std::set<std::string> warned_;
  std::unique_ptr<vita_web_face::FaceServer> server_;
  spdlog::logger* log_ = nullptr;

  std::deque<Line> lines_;
  std::map<std::string, json> speeches_;  // visemes of speeches not yet ended
  std::deque<std::string> speech_order_;  // their ids, oldest first
  json line_ = nullptr;                   // the last line's message
  json playing_ = nullptr;
  json gaze_ = nullptr;
  long long line_count_ = 0;
};

}  // namespace

VITA_PLUGIN(WebFace)
