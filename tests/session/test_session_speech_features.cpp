// utility.session called as the session tree calls it, with detector.speech_features' turn
// events on its `speech_features` input: each turn's features land in that turn's line of
// turns.jsonl, whether they come before the turn is recorded or after, and a line whose
// features never come is still written, in order.
#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

namespace fs = std::filesystem;
using nlohmann::json;
using vita::test::TempDir;

namespace {

struct SessionUnderTest {
  std::shared_ptr<vita::Node> node;
  vita::testing::RecordingContext ctx;
  fs::path record;

  explicit SessionUnderTest(const fs::path& records) {
    static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
    node =
        vita::test::configured_node(registry, "utility.session",
                                    {{"study", (fs::path(VITA_SOURCE_DIR) / "configs/studies/default.toml").string()},
                                     {"records", records.string()}});
    record = call("begin", {{"coachee", "F01"}, {"week", 1}})["record_dir"].get<std::string>();
  }

  json call(const std::string& service, const json& fields) {
    vita::msg::Record r;
    r.fields = fields;
    return vita::msg::Record::from_message(node->on_request(ctx, service, r.to_message())).fields;
  }

  // One answer as detector.vad reports it (start_s/end_s in stream seconds), or typed (no span).
  void observe(std::optional<std::pair<double, double>> span) {
    json eot = {{"text", "an answer"}, {"speech_s", 2.0}, {"silence_s", 1.0}, {"measured", span ? "audio" : "typed"}};
    if (span) {
      eot["start_s"] = span->first;
      eot["end_s"] = span->second;
    }
    call("observe", eot);
  }

  void features(int turn, double start_s, double end_s, double loudness) {
    vita::msg::Event e;
    e.label = "speech_features";
    e.data = {{"turn", turn},
              {"start_s", start_s},
              {"end_s", end_s},
              {"frames", 200},
              {"voiced_frames", 150},
              {"speech_s", end_s - start_s},
              {"features", {{"Loudness_sma3_amean", loudness}}}};
    const vita::Message m = e.to_message();
    node->on_message(ctx, vita::Input{"speech_features", m});
  }

  // detector.speech_features' end_of_input, after its last turn.
  void features_ended() {
    vita::msg::Event e;
    e.label = "end_of_input";
    const vita::Message m = e.to_message();
    node->on_message(ctx, vita::Input{"speech_features", m});
  }

  std::vector<json> lines() const { return vita::test::turns_of(record); }
};

}  // namespace

TEST_CASE("each turn's speech features go into its line of turns.jsonl, early or late", "[session][speech_features]") {
  TempDir dir;
  SessionUnderTest s(dir.path() / "records");

  // Features that come before the turn is recorded (the usual case: the features node is fast).
  s.features(1, 1.0, 3.0, 0.5);
  s.observe(std::make_pair(1.0, 3.0));
  s.call("record_turn", {{"action", {{"action", "follow_up"}}}});
  auto lines = s.lines();
  REQUIRE(lines.size() == 1);
  REQUIRE(lines[0]["speech_features"].is_object());
  CHECK(lines[0]["speech_features"]["features"]["Loudness_sma3_amean"] == 0.5);
  CHECK(lines[0]["speech_features"]["start_s"] == 1.0);
  CHECK_FALSE(lines[0]["speech_features"].contains("turn"));  // the features node's count, not the session's

  // Features that come after record_turn: the line waits for them, and they are its own
  // (another turn's features do not match).
  s.observe(std::make_pair(5.0, 7.5));
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  CHECK(s.lines().size() == 1);
  s.features(9, 20.0, 21.0, 0.9);
  CHECK(s.lines().size() == 1);
  s.features(2, 5.0, 7.5, 0.7);
  lines = s.lines();
  REQUIRE(lines.size() == 2);
  CHECK(lines[1]["turn"] == 1);
  CHECK(lines[1]["speech_features"]["features"]["Loudness_sma3_amean"] == 0.7);

  // Features that never come: the wait ends at the timer, or at the next line, which keeps
  // the lines in order.
  s.observe(std::make_pair(10.0, 11.0));
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  CHECK(s.lines().size() == 2);
  // The wait's timer comes due, as the host would fire it.
  REQUIRE_FALSE(s.ctx.active_timers().empty());
  s.ctx.fire_timer(*s.node, s.ctx.active_timers().back());
  lines = s.lines();
  REQUIRE(lines.size() == 3);
  CHECK(lines[2]["speech_features"].is_null());
  s.observe(std::make_pair(12.0, 13.0));
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  s.observe(std::make_pair(14.0, 15.0));
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  lines = s.lines();
  REQUIRE(lines.size() == 4);
  CHECK(lines[3]["turn"] == 3);
  CHECK(lines[3]["speech_features"].is_null());

  // A typed answer has no span: its line is written at once, without the key. The held
  // line goes first.
  s.observe(std::nullopt);
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  lines = s.lines();
  REQUIRE(lines.size() == 6);
  CHECK(lines[4]["turn"] == 4);
  CHECK(lines[5]["turn"] == 5);
  CHECK_FALSE(lines[5].contains("speech_features"));

  // The end writes a line still waiting.
  s.observe(std::make_pair(16.0, 17.0));
  s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  s.call("end", {{"reason", "completed"}});
  lines = s.lines();
  REQUIRE(lines.size() == 7);
  CHECK(lines[6]["speech_features"].is_null());
  CHECK(vita::test::read_json(fs::path(s.record) / "session.json")["turns_recorded"] == 7);
}

TEST_CASE("without a features node a turn measured from audio is written at once", "[session][speech_features]") {
  TempDir dir;
  SessionUnderTest s(dir.path() / "records");
  s.observe(std::make_pair(1.0, 3.0));
  s.call("record_turn", {{"action", {{"action", "follow_up"}}}});
  const auto lines = s.lines();
  REQUIRE(lines.size() == 1);
  CHECK_FALSE(lines[0].contains("speech_features"));
}

TEST_CASE("after the features node's end_of_input no line waits for features",
          "[session][speech_features][end_of_stream]") {
  TempDir dir;
  SessionUnderTest s(dir.path() / "records");
  const auto answer = [&](double start_s, double end_s) {
    s.observe(std::make_pair(start_s, end_s));
    s.call("record_turn", {{"action", {{"action", "summarise"}}}});
  };
  s.features(1, 1.0, 3.0, 0.5);
  answer(1.0, 3.0);
  // The last answer's features never come (the audio ended before it could be summarised):
  // its line waits, until the end of the features says no more will come.
  answer(5.0, 7.5);
  REQUIRE(s.lines().size() == 1);
  s.features_ended();
  const auto lines = s.lines();
  REQUIRE(lines.size() == 2);
  CHECK(lines[1]["speech_features"].is_null());
  // A turn recorded after it is written at once.
  answer(9.0, 10.0);
  CHECK(s.lines().size() == 3);
}
