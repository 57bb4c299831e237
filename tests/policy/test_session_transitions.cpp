// Training data from session records: the turns utility.session writes become transitions
// (s_t, a_t, r_{t+1}, s_{t+1}, done), read by the vita_dqn library and by `vita train-policy`
// from a turns.jsonl, a record directory or a records root; hand-written records with known
// pairs, records of real `vita run` sessions, and errors naming file and line.
#include <vita_dqn/transitions.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <fstream>
#include <functional>

namespace fs = std::filesystem;
namespace dqn = vita::dqn;
using nlohmann::json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

const fs::path kRecords = fs::path(VITA_SOURCE_DIR) / "tests" / "fixtures" / "policy" / "session-records";
const fs::path kCompleted = kRecords / "P01" / "week1-20250301T100000Z";
const fs::path kEndOfInput = kRecords / "P01" / "week2-20250308T100000Z";
const fs::path kFlagged = kRecords / "P02" / "week3-20250315T100000Z";
const fs::path kStoppedAtClosing = kRecords / "P03" / "week4-20250322T100000Z";

Eigen::VectorXd state_of(const json& turn) {
  const auto v = turn["state"].get<std::vector<double>>();
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

struct Expected {
  int from;  // index of the turn line of s_t; s_{t+1} is line `to`
  int to;
  int action;
  double reward;
  bool done;
};

// Compares the transitions with the pairs of the record's own lines.
void check_pairs(const dqn::Dataset& set, const fs::path& record, const std::vector<Expected>& expected) {
  const auto turns = vita::test::read_json_lines(record / "turns.jsonl");
  REQUIRE(set.transitions.size() == expected.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    INFO(record.filename().string() << " transition " << i);
    const auto& t = set.transitions[i];
    const auto& e = expected[i];
    CHECK(t.state == state_of(turns[static_cast<std::size_t>(e.from)]));
    CHECK(t.next_state == state_of(turns[static_cast<std::size_t>(e.to)]));
    CHECK(t.action == e.action);
    CHECK(t.reward == e.reward);
    CHECK(t.done == e.done);
  }
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const dqn::DataError& e) {
    return e.what();
  }
  return "(no DataError)";
}

// One line of a session record as utility.session writes it, for the error cases.
std::string turn_line(int turn, const std::string& action, const std::string& reward, const std::string& reward_for,
                      const std::string& state = "[1,0,0,0,0.3,6,0,0,0,1,0]") {
  std::string line = "{\"turn\":" + std::to_string(turn) + ",\"state\":" + state + ",\"reward\":" + reward +
                     ",\"reward_for\":" + reward_for;
  if (!action.empty()) line += ",\"action\":{\"action\":\"" + action + "\",\"index\":0,\"q_values\":[0,0,0]}";
  return line + "}\n";
}

vita::test::CommandResult train(const std::string& data, const TempDir& dir, const std::string& extra = "") {
  return run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " train-policy " + shell_quote(data) +
                     " --out " + shell_quote((dir / "model.json").string()) + " --epochs 2 --hidden 8 " + extra);
}

}  // namespace

TEST_CASE("a completed session's turns pair into transitions, the last one terminal, forced repairs left out",
          "[policy][records]") {
  const auto set = dqn::load_session_record(kCompleted);
  CHECK(set.state_dim == 11);
  CHECK(set.sessions == 1);
  CHECK(set.turns == 5);
  CHECK(set.repairs == 1);
  CHECK(set.terminal_sessions == 1);
  CHECK(set.end_reasons == std::map<std::string, std::size_t>{{"completed", 1}});
  // Turn 2's forced repair (rewarded at turn 3) has no Q output: no pair 2 -> 3.
  check_pairs(set, kCompleted, {{0, 1, 1, -2.0, false}, {1, 2, 0, -9.0, false}, {3, 4, 2, 4.0, true}});

  // The same file given as turns.jsonl reads session.json beside it.
  const auto same = dqn::load_transitions(kCompleted / "turns.jsonl");
  check_pairs(same, kCompleted, {{0, 1, 1, -2.0, false}, {1, 2, 0, -9.0, false}, {3, 4, 2, 4.0, true}});
}

TEST_CASE("sessions cut short keep their transitions, none of them terminal", "[policy][records]") {
  SECTION("end of input: the last decided action has no reward, so no transition") {
    const auto set = dqn::load_session_record(kEndOfInput);
    CHECK(set.terminal_sessions == 0);
    CHECK(set.end_reasons.at("end_of_input") == 1);
    check_pairs(set, kEndOfInput, {{0, 1, 0, -9.0, false}, {1, 2, 1, -5.0, false}});
  }
  SECTION("flagged input") {
    const auto set = dqn::load_session_record(kFlagged);
    CHECK(set.end_reasons.at("flagged_input") == 1);
    check_pairs(set, kFlagged, {{0, 1, 1, -6.0, false}});
  }
  SECTION("stopped during the closing, after the last answer: the policy's episode had ended") {
    const auto set = dqn::load_session_record(kStoppedAtClosing);
    CHECK(set.terminal_sessions == 1);
    check_pairs(set, kStoppedAtClosing, {{0, 1, 0, -7.0, false}, {1, 2, 2, -2.0, true}});
  }
}

TEST_CASE("a killed session's record reads as interrupted, its torn last line left out with a warning",
          "[policy][records]") {
  // The end_of_input record as a kill -9 leaves it: session.json as the session began (no
  // end), and a line cut off in the middle of its writing after the last whole one.
  TempDir dir;
  const fs::path record = dir.path() / "P01" / "week2-killed";
  fs::create_directories(record);
  json meta = vita::test::read_json(kEndOfInput / "session.json");
  for (const char* key : {"end_reason", "end_detail", "ended_utc"}) meta.erase(key);
  std::ofstream(record / "session.json") << meta.dump(2);
  std::ifstream whole(kEndOfInput / "turns.jsonl");
  const std::string turns((std::istreambuf_iterator<char>(whole)), std::istreambuf_iterator<char>());
  const std::string first = turns.substr(0, turns.find('\n'));
  std::ofstream(record / "turns.jsonl", std::ios::binary) << turns << first.substr(0, first.size() / 3);

  const auto set = dqn::load_session_record(record);
  check_pairs(set, kEndOfInput, {{0, 1, 0, -9, false}, {1, 2, 1, -5, false}});
  CHECK(set.end_reasons == std::map<std::string, std::size_t>{{"interrupted", 1}});
  REQUIRE(set.warnings.size() == 1);
  CHECK_THAT(set.warnings[0], Contains((record / "turns.jsonl").string() + ":4: the last line is cut off"));

  // Killed before its first turn: a session all the same, with nothing to learn from.
  std::ofstream(record / "turns.jsonl", std::ios::trunc);
  const auto empty = dqn::load_session_record(record);
  CHECK(empty.sessions == 1);
  CHECK(empty.transitions.empty());
  CHECK(empty.end_reasons == std::map<std::string, std::size_t>{{"interrupted", 1}});
}

TEST_CASE("concatenated turns of several sessions are never paired across sessions", "[policy][records]") {
  TempDir dir;
  std::string text;
  for (const auto& record : {kEndOfInput, kCompleted}) {
    std::ifstream in(record / "turns.jsonl");
    text += std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  // No session.json beside it: turn 0 starts the next session. Pairing the end-of-input
  // session's last decision with the completed session's first line would be an error
  // (that line has no reward).
  const auto file = dir.write("all.jsonl", text);
  const auto set = dqn::load_transitions(file);
  CHECK(set.sessions == 2);
  CHECK(set.turns == 8);
  CHECK(set.end_reasons == std::map<std::string, std::size_t>{{"unknown", 2}});
  REQUIRE(set.transitions.size() == 5);
  CHECK(set.transitions[1].done == false);  // end of input: truncated, not terminal
  CHECK(set.transitions[1].next_state == state_of(vita::test::read_json_lines(kEndOfInput / "turns.jsonl")[2]));
  CHECK(set.transitions[4].done == true);
}

TEST_CASE("vita train-policy trains from a records root, a record directory and a turns.jsonl",
          "[policy][records][cli]") {
  TempDir dir;
  auto r = train(kRecords.string(), dir);
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("4 session(s), 13 turns: 8 transitions, 2 ending at the last answer (terminal); "
                             "1 forced repair(s) left out; ended: completed 1 end_of_input 1 flagged_input 1 "
                             "stopped before the session ended 1"));
  CHECK_THAT(r.out, Contains(": 8 transitions (state size 11)"));
  CHECK_THAT(r.out, Contains("held-out TD error: huber "));
  std::ifstream model(dir / "model.json");
  const json doc = json::parse(model);
  CHECK(doc["metadata"]["sessions"] == 4);
  CHECK(doc["metadata"]["transitions"] == 8);

  r = train(kRecords.string() + "/P01", dir);  // a coachee's folder
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("2 session(s), 8 turns: 5 transitions"));
  r = train(kCompleted.string(), dir, "--holdout 0");
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("1 session(s), 5 turns: 3 transitions, 1 ending at the last answer"));
  r = train((kCompleted / "turns.jsonl").string(), dir, "--holdout 0");
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Contains("1 session(s), 5 turns: 3 transitions"));
}

TEST_CASE("session turns with errors are refused with file and line", "[policy][records]") {
  TempDir dir;
  auto check_error = [&](const std::string& lines, const std::string& expected) {
    const auto file = dir.write("bad/turns.jsonl", lines);
    INFO(lines);
    CHECK_THAT(error_of([&] { dqn::load_transitions(file); }), Contains(file.string() + ":" + expected));
  };
  const std::string first = turn_line(0, "follow_up", "null", "null");
  check_error(first + "{\"turn\": 1, \"state\": [1,0,0\n", "2: not valid JSON");
  check_error(first + turn_line(1, "summarise", "null", "\"follow_up\""),
              "2: 'reward' must be a finite number, the reward of turn 0's follow_up (line 1); got null");
  check_error(first + turn_line(1, "summarise", "-1.5", "\"summarise\""),
              "2: 'reward_for' is \"summarise\", but turn 0 (line 1) decided \"follow_up\"");
  check_error(first + "\n" + turn_line(2, "", "1", "\"follow_up\""),
              "3: turn 2 follows turn 0 (line 1): a turn is missing or the lines are out of order");
  check_error(first + turn_line(1, "smile", "1", "\"follow_up\""), "2: 'action' must be the decision of the turn");
  check_error(first + turn_line(1, "", "1", "\"follow_up\"", "[1,0,0,0,0.3,6,0,0,0,1]"),
              "2: 'state' has 10 values, expected 11");
  check_error(first + "{\"state\": [1,0,0,0,0.3,6,0,0,0,1,0], \"reward\": 1}\n",
              "2: 'turn' must be the turn's index in its session, an integer >= 0, got none");
  check_error(first +
                  "{\"turn\": 1, \"state\": [1,0,0,0,0.3,6,0,0,0,1,0], \"reward\": 1, "
                  "\"next_state\": [1,0,0,0,0.3,6,0,0,0,1,0], \"action\": 1, \"done\": true}\n",
              "2: has 'next_state', but the file's first turn line had none");

  // With its session.json the file is one record: a second turn 0 is an error, not a new session.
  dir.write("bad/session.json", "{\"coachee\": \"P01\", \"end_reason\": \"completed\"}\n");
  check_error(first + turn_line(1, "", "2", "\"follow_up\"") + first, "3: turn 0 again after turn 1");
  dir.write("bad/session.json", "{\"coachee\": \"P01\", \"end_rea");
  CHECK_THAT(error_of([&] { dqn::load_transitions(dir / "bad" / "turns.jsonl"); }),
             Contains((dir / "bad" / "session.json").string() + ": not valid JSON"));
  CHECK_THAT(error_of([&] { dqn::load_session_record(dir.path()); }),
             Contains(dir.path().string() + ": not a session record (no session.json"));
}

TEST_CASE("vita train-policy reports bad records and directories without records", "[policy][records][cli]") {
  TempDir dir;
  const auto record = dir.path() / "records" / "P09" / "week1-x";
  dir.write("records/P09/week1-x/session.json", "{\"coachee\": \"P09\", \"end_reason\": \"completed\"}\n");
  dir.write("records/P09/week1-x/turns.jsonl",
            turn_line(0, "follow_up", "null", "null") + turn_line(1, "new_episode", "\"high\"", "\"follow_up\""));
  auto r = train((dir.path() / "records").string(), dir);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains((record / "turns.jsonl").string() +
                             ":2: 'reward' must be a finite number, the reward of turn 0's follow_up (line 1); "
                             "got \"high\""));
  fs::create_directories(dir.path() / "empty" / "P01");
  r = train((dir.path() / "empty").string(), dir);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains((dir.path() / "empty").string() + ": no session records in or below it"));
  CHECK_FALSE(fs::exists(dir / "model.json"));
}

TEST_CASE("records of real vita run sessions train a policy with one transition per rewarded decision",
          "[policy][records][cli][session]") {
  TempDir dir;
  const fs::path records = dir.path() / "records";
  const fs::path pipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "vita-prescripted.toml";
  auto session = [&](const std::string& coachee, const std::string& answers) {
    const auto input = dir.write(coachee + ".txt", answers);
    const auto r =
        run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
                    " --coachee " + coachee + " --week 1 --set " +
                    shell_quote("session.records=\"" + records.string() + "\"") + " < " + shell_quote(input.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
    std::vector<fs::path> found;
    for (const auto& e : fs::directory_iterator(records / coachee)) found.push_back(e.path());
    REQUIRE(found.size() == 1);
    return found[0];
  };
  // The study's 8 answers: 7 decided turns (follow_up, summarise, new_episode, ...), each
  // rewarded by the next answer; the last answer closes the episode.
  const auto whole = session("R01",
                             "On Saturday I had breakfast on the balcony in the sun.\n"
                             "The birds were loud and the coffee was perfect.\n"
                             "I felt slow and relaxed, no hurry at all.\n"
                             "Then my friend Tom called and we went to the market.\n"
                             "We bought strawberries and ate them on a bench.\n"
                             "In the evening I played the piano for an hour.\n"
                             "It reminded me of my teacher.\n"
                             "That was all, thanks.\n");
  // Input ends after 3 answers: 3 decisions, of which the first 2 were rewarded.
  const auto cut = session("R02", "I baked bread with my son.\nIt smelled wonderful.\nWe ate it warm.\n");

  const auto set = dqn::load_session_record(whole);
  CHECK(set.end_reasons.at("completed") == 1);
  const std::vector<int> script = {1, 0, 2};  // follow_up, summarise, new_episode
  std::vector<Expected> expected;
  const auto turns = vita::test::read_json_lines(whole / "turns.jsonl");
  REQUIRE(turns.size() == 8);
  for (int t = 0; t < 7; ++t)
    expected.push_back({t, t + 1, script[static_cast<std::size_t>(t % 3)],
                        turns[static_cast<std::size_t>(t + 1)]["reward"].get<double>(), t == 6});
  check_pairs(set, whole, expected);
  const auto short_set = dqn::load_session_record(cut);
  CHECK(short_set.end_reasons.at("end_of_input") == 1);
  const auto cut_turns = vita::test::read_json_lines(cut / "turns.jsonl");
  check_pairs(
      short_set, cut,
      {{0, 1, 1, cut_turns[1]["reward"].get<double>(), false}, {1, 2, 0, cut_turns[2]["reward"].get<double>(), false}});

  const auto r = train(records.string(), dir);
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("2 session(s), 11 turns: 9 transitions, 1 ending at the last answer (terminal); "
                             "ended: completed 1 end_of_input 1"));
  CHECK_THAT(r.out, Contains("9 transitions (state size 11); 8 for training, 1 held out"));
}
