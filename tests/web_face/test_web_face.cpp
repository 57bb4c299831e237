// actuator.web_face in a real browser: the plugin library's node, its handlers called
// directly (so each test says exactly what the face is told), serving its installed page to
// Debian's chromium, headless, driven by playwright-core (tests/web_face/driver.mjs). The
// visemes are real actuator.tts_flite output. The tests assert what the page shows, never how
// fast: timing is the bench's (vita_bench's web_face section).
#include <vita/core/plugin_registry.hpp>
#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <vita_test/browser.hpp>
#include <vita_test/event.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/temp_dir.hpp>

#include <cstdlib>
#include <filesystem>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <set>
#include <thread>

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

vita::core::PluginRegistry& registry() {
  static vita::core::PluginRegistry r({VITA_PLUGIN_DIR});
  return r;
}

// The web face's node, started on a free port (unless `params` names one).
struct Face {
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx{"face"};
  std::string url;
  int port = 0;

  explicit Face(json params = json::object()) {
    json p = {{"port", 0}, {"idle_motion", false}};
    p.update(params);
    node = vita::test::configured_node(registry(), "actuator.web_face", p);
    node->start(ctx);
    const auto status = ctx.on<vita::msg::Event>("status");
    REQUIRE(status.size() == 1);
    url = status[0].data.at("url").get<std::string>();
    port = status[0].data.at("port").get<int>();
  }
  ~Face() { stop(); }
  void stop() {
    if (!node) return;
    ctx.begin_stop();
    node->stop(ctx);
    node.reset();
  }
  void say(const std::string& text, const std::string& emotion) {
    vita::msg::Utterance u;
    u.text = text;
    u.emotion = emotion;
    u.header.wall_ns = vita::wall_now_ns();
    node->on_message(ctx, vita::Input{"utterance", u.to_message()});
  }
  void deliver(const std::string& port_name, const vita::Message& m) {
    node->on_message(ctx, vita::Input{port_name, m});
  }
  // The host's timer ticks until `done` (audio = none keeps the line's time on its timer).
  template <typename Done>
  void tick_until(Done done) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!done()) {
      REQUIRE(std::chrono::steady_clock::now() < deadline);
      node->on_timer(ctx, 1);
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  std::vector<vita::msg::Event> spoken() const { return ctx.on<vita::msg::Event>("spoken"); }
};

// actuator.tts_flite's `phonemes` events for a line: real visemes with real timings.
std::vector<vita::Message> flite_timings(const std::string& text) {
  vita::testing::RecordingContext ctx("voice");
  auto tts = vita::test::configured_node(registry(), "actuator.tts_flite", json::object());
  tts->start(ctx);
  vita::msg::Utterance u;
  u.text = text;
  tts->on_message(ctx, vita::Input{"utterance", u.to_message()});
  ctx.begin_stop();
  tts->stop(ctx);
  std::vector<vita::Message> out;
  for (const auto& [port, m] : ctx.published)
    if (port == "timings") out.push_back(m);
  REQUIRE(!out.empty());
  return out;
}

vita::test::Browser& browser() {
  static vita::test::Browser b(VITA_SOURCE_DIR "/tests/web_face");
  return b;
}

std::string quoted(const std::string& s) { return json(s).dump(); }

// A page of the face, connected.
int open_face(const Face& face) {
  const int page = browser().open(face.url);
  browser().wait(page, "window.vitaFace && window.vitaFace.snapshot().connected");
  return page;
}

// Waits until the page's snapshot satisfies the JavaScript condition on `s`; returns it.
json wait_for(int page, const std::string& condition, int timeout_ms = 15000) {
  return browser().wait(
      page, "(() => { const s = window.vitaFace.snapshot(); return (" + condition + ") ? s : null; })()", timeout_ms);
}

// The server sends its messages in order: once the page looks where it was told last, it
// has had everything sent before.
void sync(Face& face, int page) {
  static int n = 0;
  const double x = 0.01 * ++n;
  face.deliver("gaze", vita::test::event_message("gaze", {{"x", x}, {"y", 0}}));
  (void)wait_for(page, "s.gaze && Math.abs(s.gaze.x - " + std::to_string(x) + ") < 1e-6");
}

// The status line the face's server answers a WebSocket upgrade with, sent by hand with the
// given Host and (unless empty) Origin.
std::string upgrade_status(int port, const std::string& host, const std::string& origin) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  REQUIRE(fd >= 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  REQUIRE(::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0);
  const std::string request = "GET /ws HTTP/1.1\r\nHost: " + host +
                              "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                              "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n" +
                              (origin.empty() ? "" : "Origin: " + origin + "\r\n") + "\r\n";
  REQUIRE(::write(fd, request.data(), request.size()) == static_cast<ssize_t>(request.size()));
  std::string reply;
  char buf[512];
  while (reply.find("\r\n") == std::string::npos) {
    const auto n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    reply.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  return reply.substr(0, reply.find("\r\n"));
}

}  // namespace

TEST_CASE("web_face: the page loads from the plugin's data folder and connects", "[web_face]") {
  Face face;
  CHECK(face.url == "http://127.0.0.1:" + std::to_string(face.port) + "/");
  const int page = browser().open(face.url);
  const auto s = wait_for(page, "s.connected");
  CHECK(s.at("emotion") == "neutral");
  CHECK(s.at("caption").is_null());
  CHECK(s.at("mouth").get<std::string>().rfind("M", 0) == 0);
  // Only the page's own files are served.
  CHECK(browser().eval(page, "fetch('/face.js').then(r => r.status)") == 200);
  CHECK(browser().eval(page, "fetch('/../CMakeLists.txt').then(r => r.status)") == 404);
  CHECK(browser().eval(page, "fetch('/web_face.cpp').then(r => r.status)") == 404);
}

TEST_CASE("web_face: an utterance moves the mouth with flite's visemes and shows the caption", "[web_face]") {
  Face face;  // audio = none: no speaker, so the caption shows and the face keeps the time
  const int page = open_face(face);
  const auto before = wait_for(page, "s.settled");
  const std::string line = "Tell me about something good that happened to you this week.";
  face.say(line, "happy");
  for (const auto& m : flite_timings(line)) face.deliver("timings", m);

  // The mouth opens on a viseme of the line while the caption shows it.
  const auto moving = wait_for(page, "s.caption === " + quoted(line) + " && s.viseme !== 'sil'");
  CHECK(moving.at("emotion") == "happy");
  CHECK(moving.at("playing") == "tts-1");
  CHECK(moving.at("mouth") != before.at("mouth"));

  // When the visemes are over the face reports the line spoken, and the mouth closes again.
  face.tick_until([&] { return !face.spoken().empty(); });
  const auto spoken = face.spoken();
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0].data.at("utterance") == "tts-1");
  CHECK(spoken[0].data.at("text") == line);
  const auto after = wait_for(page, "s.playing === null && s.settled");
  CHECK(after.at("caption") == line);
  CHECK(after.at("metrics").size() == 1);
}

TEST_CASE("web_face: with the host's audio the mouth waits for the speaker's playback", "[web_face]") {
  Face face(json{{"audio", "host"}});
  const int page = open_face(face);
  const std::string line = "That sounds like a lovely afternoon.";
  face.say(line, "calm");
  for (const auto& m : flite_timings(line)) face.deliver("timings", m);
  sync(face, page);
  auto s = browser().snapshot(page);
  CHECK(s.at("playing").is_null());  // the visemes are there, the audio has not started
  CHECK(s.at("viseme") == "sil");
  CHECK(s.at("caption").is_null());  // audio: no caption unless caption = "always"

  face.deliver("playback", vita::test::event_message("playback_start", {{"utterance", "tts-1"}}));
  s = wait_for(page, "s.viseme !== 'sil'");
  CHECK(s.at("playing") == "tts-1");
  face.deliver("playback", vita::test::event_message("playback_end", {{"utterance", "tts-1"}, {"interrupted", true}}));
  s = wait_for(page, "s.playing === null && s.settled");
  CHECK(face.spoken().empty());  // the speaker reports it, not the face
}

TEST_CASE("web_face: audio_delay_ms starts the mouth's clock that much after playback_start", "[web_face]") {
  // A minute, so that the clock is still behind its start whatever the machine's load.
  Face face(json{{"audio", "host"}, {"audio_delay_ms", 60000}});
  const int page = open_face(face);
  const std::string line = "That sounds like a lovely afternoon.";
  face.say(line, "calm");
  for (const auto& m : flite_timings(line)) face.deliver("timings", m);
  face.deliver("playback", vita::test::event_message("playback_start", {{"utterance", "tts-1"}}));
  sync(face, page);
  auto s = browser().snapshot(page);
  CHECK(s.at("playing") == "tts-1");
  CHECK(s.at("clock_s").get<double>() < -50);  // the sound card has not played it yet
  CHECK(s.at("viseme") == "sil");
  // A page that connects now joins the same clock.
  const int two = open_face(face);
  const auto b = wait_for(two, "s.playing !== null");
  CHECK(b.at("clock_s").get<double>() < -50);
  CHECK(b.at("clock_s").get<double>() >= s.at("clock_s").get<double>() - 0.05);
}

TEST_CASE("web_face: each emotion changes the face, and VITA's words map onto the six faces", "[web_face]") {
  Face face(json{{"caption", "never"}});
  const int page = open_face(face);
  // Into the build tree: a test run leaves the clone as it was. VITA_UPDATE_DOCS=1 writes the
  // pictures that README.md and docs/robots.md show (docs/robots/), after a change to the face.
  const char* update_docs = std::getenv("VITA_UPDATE_DOCS");
  const fs::path shots = update_docs && std::string(update_docs) == "1"
                             ? fs::path(VITA_SOURCE_DIR) / "docs" / "robots"
                             : fs::path(VITA_BINARY_DIR) / "test-output" / "web_face";
  fs::create_directories(shots);
  std::map<std::string, std::string> geometry;
  for (const std::string emotion : {"neutral", "happy", "sad", "surprised", "thinking", "listening"}) {
    face.say("", emotion);
    const auto s = wait_for(page, "s.emotion === " + quoted(emotion) + " && s.settled");
    geometry[emotion] = s.at("geometry").get<std::string>();
    // The picture from a page that connects now and draws this face at once: one that eased
    // into it keeps a few edge pixels of the faces before (chromium re-rasters only what
    // changed), so the files would differ from run to run.
    const int fresh = open_face(face);
    CHECK(wait_for(fresh, "s.settled").at("geometry") == geometry[emotion]);
    const fs::path shot = shots / ("web-face-" + emotion + ".png");
    fs::remove(shot);
    browser().screenshot(fresh, shot.string());
    CHECK(fs::file_size(shot) > 1000);
    browser().command({{"op", "close"}, {"page", fresh}});
  }
  std::set<std::string> distinct;
  for (const auto& [emotion, g] : geometry) distinct.insert(g);
  CHECK(distinct.size() == geometry.size());

  // The session's own words (the exercises' [expression.*], the tree's stop line).
  for (const auto& [word, shown] : std::map<std::string, std::string>{
           {"calm", "neutral"}, {"curious", "listening"}, {"serious", "thinking"}, {"happy", "happy"}}) {
    face.say("", word);
    const auto s = wait_for(page, "s.from === " + quoted(word) + " && s.settled");
    CHECK(s.at("emotion") == shown);
    CHECK(s.at("geometry") == geometry[shown]);
  }

  // An emotion the face does not know: neutral, and one warning however often it comes.
  face.say("", "ecstatic");
  face.say("", "ecstatic");
  const auto s = wait_for(page, "s.from === 'ecstatic' && s.settled");
  CHECK(s.at("emotion") == "neutral");
  int warnings = 0;
  for (const auto& l : face.ctx.log_lines())
    if (l.level == spdlog::level::warn && l.text.find("\"ecstatic\"") != std::string::npos) ++warnings;
  CHECK(warnings == 1);
}

TEST_CASE("web_face: a line without visemes shows for its reading time, then is spoken", "[web_face]") {
  // No TTS wired: the caption is the robot's voice.
  Face face(json{{"timings_wait_ms", 0}, {"words_per_minute", 1000}});
  const int page = open_face(face);
  face.say("Welcome back to our weekly session.", "happy");
  face.tick_until([&] { return !face.spoken().empty(); });
  const auto spoken = face.spoken();
  REQUIRE(spoken.size() == 1);
  CHECK(spoken[0].data.at("utterance") == "");
  CHECK(spoken[0].data.at("text") == "Welcome back to our weekly session.");
  CHECK(spoken[0].data.at("seconds").get<double>() >= 6 * 60.0 / 1000);  // six words at 1000 a minute
  const auto s = wait_for(page, "s.caption === 'Welcome back to our weekly session.'");
  CHECK(s.at("emotion") == "happy");
  CHECK(s.at("viseme") == "sil");  // nothing to move the lips with
}

TEST_CASE("web_face: the gaze input moves the eyes", "[web_face]") {
  Face face;
  const int page = open_face(face);
  face.deliver("gaze", vita::test::event_message("gaze", {{"x", -1.0}, {"y", 0.0}}));
  const auto left = wait_for(page, "s.gaze && s.gaze.x === -1 && s.settled");
  face.deliver("gaze", vita::test::event_message("gaze", {{"x", 1.0}, {"y", 0.5}}));
  const auto right = wait_for(page, "s.gaze && s.gaze.x === 1 && s.settled");
  CHECK(left.at("geometry") != right.at("geometry"));
  // Out of range is held at the edge.
  face.deliver("gaze", vita::test::event_message("gaze", {{"x", 7.0}, {"y", -0.5}}));
  const auto held = wait_for(page, "s.gaze && s.gaze.y === -0.5 && s.settled");
  CHECK(held.at("gaze").at("x") == 1);
}

TEST_CASE("web_face: a robot file's emotions table overrides the map", "[web_face]") {
  Face face(json{{"emotions", {{"curious", "surprised"}, {"proud", "happy"}}}});
  const int page = open_face(face);
  face.say("", "curious");
  CHECK(wait_for(page, "s.from === 'curious'").at("emotion") == "surprised");
  face.say("", "proud");
  CHECK(wait_for(page, "s.from === 'proud'").at("emotion") == "happy");
}

TEST_CASE("web_face: a page reconnects to a restarted server and gets its face", "[web_face]") {
  auto first = std::make_unique<Face>();
  const int port = first->port;
  const int page = open_face(*first);
  first->say("Hello again.", "happy");
  wait_for(page, "s.caption === 'Hello again.'");

  first.reset();  // the server is gone
  wait_for(page, "!s.connected");

  Face second(json{{"port", port}});
  second.say("I am back.", "sad");
  const auto s = wait_for(page, "s.connected && s.caption === 'I am back.'", 30000);
  CHECK(s.at("emotion") == "sad");
  CHECK(s.at("connects") == 2);
}

TEST_CASE("web_face: a second page gets the same face, mid-line", "[web_face]") {
  Face face(json{{"audio", "host"}, {"caption", "always"}});
  const int one = open_face(face);
  const std::string line = "What made that moment special for you?";
  face.say(line, "curious");
  for (const auto& m : flite_timings(line)) face.deliver("timings", m);
  face.deliver("playback", vita::test::event_message("playback_start", {{"utterance", "tts-1"}}));
  const auto a = wait_for(one, "s.viseme !== 'sil'");

  const int two = open_face(face);  // connects while the line is being said
  const auto b = wait_for(two, "s.caption !== null && s.playing !== null");
  CHECK(b.at("caption") == line);
  CHECK(b.at("emotion") == a.at("emotion"));
  CHECK(b.at("from") == "curious");
  CHECK(b.at("playing") == "tts-1");
  CHECK(b.at("lines") == 1);
  // Both mouths follow the one speech clock: the second page has every viseme and its clock,
  // read later, is not behind the first page's (give or take the message's way to it).
  CHECK(b.at("visemes") == a.at("visemes"));
  CHECK(b.at("clock_s").get<double>() >= a.at("clock_s").get<double>() - 0.05);

  face.deliver("playback", vita::test::event_message("playback_end", {{"utterance", "tts-1"}}));
  wait_for(one, "s.playing === null");
  wait_for(two, "s.playing === null");
}

TEST_CASE("web_face: speeches whose playback never ends are not kept for ever", "[web_face]") {
  Face face(json{{"audio", "host"}});
  for (int i = 1; i <= 40; ++i) {
    face.say("Line " + std::to_string(i) + ".", "calm");
    face.deliver("timings",
                 vita::test::event_message(
                     "phonemes", {{"utterance", "tts-" + std::to_string(i)},
                                  {"visemes", json::array({{{"viseme", "aa"}, {"start_s", 0.0}, {"end_s", 0.2}}})}}));
  }
  // The speaker never said any of them (no playback events): a page connecting now gets the
  // last few, not all forty.
  const int page = open_face(face);
  const auto s = wait_for(page, "s.lines === 40");
  CHECK(s.at("speeches").get<int>() > 0);
  CHECK(s.at("speeches").get<int>() <= 16);
}

TEST_CASE("web_face: bad parameters are configure errors naming the parameter", "[web_face]") {
  Face face;
  auto configure = [](json p) { vita::test::configured_node(registry(), "actuator.web_face", p); };
  try {
    configure({{"port", face.port}});
    FAIL("a taken port was accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "port");
    CHECK_THAT(e.what(), Catch::Contains("cannot listen on 127.0.0.1:" + std::to_string(face.port)));
  }
  try {
    configure({{"port", 0}, {"host", "localhost:80"}});
    FAIL("a bad host was accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "host");
    CHECK_THAT(e.what(), Catch::Contains("\"localhost:80\" is not an IP address"));
  }
  try {
    configure({{"port", 0}, {"emotions", {{"curious", "puzzled"}}}});
    FAIL("an unknown face was accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "emotions");
    CHECK_THAT(e.what(), Catch::Contains("emotions.curious") && Catch::Contains("\"puzzled\""));
  }
  vita::test::TempDir empty;
  try {
    configure({{"port", 0}, {"page_dir", empty.path().string()}});
    FAIL("a folder without the page was accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "page_dir");
    CHECK_THAT(e.what(), Catch::Contains((empty.path() / "index.html").string()));
  }
}

TEST_CASE("web_face: only the face's own pages get the lines (no other site, no other host name)", "[web_face]") {
  Face face;
  const std::string here = "127.0.0.1:" + std::to_string(face.port);
  CHECK_THAT(upgrade_status(face.port, here, "http://" + here), Catch::Contains("101"));
  CHECK_THAT(upgrade_status(face.port, "localhost:" + std::to_string(face.port), ""), Catch::Contains("101"));
  // A page of another site open in the same browser would read the coachee's lines.
  CHECK_THAT(upgrade_status(face.port, here, "http://evil.example"), Catch::Contains("403"));
  // DNS rebinding: another site's name pointed at 127.0.0.1, so Origin and Host agree.
  CHECK_THAT(upgrade_status(face.port, "evil.example:" + std::to_string(face.port),
                            "http://evil.example:" + std::to_string(face.port)),
             Catch::Contains("403"));

  // In a browser: a page served by another face (another origin) cannot connect to this one.
  Face other;
  const int page = open_face(other);
  const auto result =
      browser().eval(page, "new Promise(r => { const ws = new WebSocket('ws://" + here +
                               "/ws'); ws.onopen = () => r('open'); ws.onclose = () => r('refused'); })");
  CHECK(result == "refused");
}
