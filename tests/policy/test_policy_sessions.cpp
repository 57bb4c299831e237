// policy.dqn's inputs and files in whole sessions as a lab runs them: the real `vita run` of
// the shipped pipelines, typed answers on stdin, the record and the coachee's model read back.
#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <algorithm>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using Catch::Contains;
using nlohmann::json;
using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using vita::test::turns_of;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";

vita::test::CommandResult run_session(const TempDir& dir, const std::string& pipeline, const std::string& answers,
                                      const std::string& extra = "") {
  const auto input = dir.write("answers.txt", answers);
  return run_command("cd " + shell_quote(dir.path().string()) + " && env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) +
                     " run " + shell_quote((kConfigs / "pipelines" / pipeline).string()) +
                     " --coachee P01 --week 1 --records records --models models " + extra + " < " +
                     shell_quote(input.string()));
}

// A pasted answer of `bytes` bytes: 16 KB are some 2,900 words, 1,170 s at the console's 150
// words a minute, 32 times the longest answer the generic model was trained on. (The clip does
// not depend on the size; the issue's 1 MB has a test of its own below.)
std::string pasted_answer(std::size_t bytes) {
  const std::string words[] = {"we ", "walked ", "along ", "the ", "old ", "harbour "};
  std::string s;
  for (std::size_t i = 0; s.size() < bytes; ++i) s += words[i % 6];
  return s;
}

// The default study's eight answers with answer 2 pasted (16 KB) and answer 5 long (4 KB),
// both far beyond any speech duration the model was trained on.
std::string answers_with_pasted() {
  std::istringstream in(vita::test::kEightAnswers);
  std::string out, line;
  for (int i = 0; std::getline(in, line); ++i)
    out += (i == 1 ? pasted_answer(16 * 1024) : i == 4 ? pasted_answer(4 * 1024) : line) + "\n";
  return out;
}

// A whole session of `pipeline` with the pasted answers; it must complete.
std::string pasted_session(const TempDir& dir, const std::string& pipeline) {
  const auto r = run_session(dir, pipeline, answers_with_pasted());
  INFO(r.out.substr(0, 4000));
  REQUIRE(r.status == 0);
  return r.out;
}

fs::path only_record(const TempDir& dir) {
  std::vector<fs::path> found;
  for (const auto& e : fs::directory_iterator(dir / "records" / "P01")) found.push_back(e.path());
  REQUIRE(found.size() == 1);
  return found[0];
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The state clipped to a model file's input_ranges, computed here from the file's numbers.
Eigen::VectorXd clipped_to(const json& model, const json& state) {
  Eigen::VectorXd x(11);
  for (std::size_t i = 0; i < 11; ++i)
    x[static_cast<Eigen::Index>(i)] = std::clamp(state[i].get<double>(), model["input_ranges"]["min"][i].get<double>(),
                                                 model["input_ranges"]["max"][i].get<double>());
  return x;
}

// The largest |Q| a reward in [-20, 20] discounted by gamma 0.9 can give: 20 / (1 - 0.9).
constexpr double kQBound = 200;

}  // namespace

TEST_CASE("a pasted answer reaches the frozen policy clipped to the model's trained range",
          "[policy][ranges][session]") {
  TempDir dir;
  const std::string out = pasted_session(dir, "vita-generic.toml");
  const json generic = read_json(kConfigs / "models" / "generic.json");
  REQUIRE(generic.contains("input_ranges"));
  const auto model = vita::dqn::load_model(kConfigs / "models" / "generic.json", {}, false, 0);

  const auto turns = turns_of(only_record(dir));
  REQUIRE(turns.size() == 8);
  const json& big = turns[1];
  // The record keeps what the console measured; the network saw it clipped.
  REQUIRE(big["state"][5].get<double>() > 1000);
  const Eigen::VectorXd seen = clipped_to(generic, big["state"]);
  CHECK(seen[5] == generic["input_ranges"]["max"][5].get<double>());
  const Eigen::VectorXd expected = model.agent.online().predict(seen);
  REQUIRE(big["action"]["q_values"].size() == 3);
  for (Eigen::Index a = 0; a < 3; ++a) {
    const double q = big["action"]["q_values"][static_cast<std::size_t>(a)].get<double>();
    CHECK(q == Approx(expected[a]).margin(1e-9));
    CHECK(std::abs(q) < kQBound);
  }
  // One warning per session for the entry, though two answers were clipped.
  CHECK(count(out, "state[5]") == 1);
  CHECK_THAT(out, Contains("speech"));
}

TEST_CASE("a pasted answer is stored clipped in the adaptive coachee's replay buffer", "[policy][ranges][session]") {
  TempDir dir;
  const std::string out = pasted_session(dir, "console.toml");
  const json saved = read_json(dir / "models" / "P01.json");
  const json generic = read_json(kConfigs / "models" / "generic.json");
  REQUIRE(saved.contains("input_ranges"));
  CHECK(saved["input_ranges"] == generic["input_ranges"]);  // the coachee's model starts from the generic one

  const auto turns = turns_of(only_record(dir));
  REQUIRE(turns.size() == 8);
  for (const auto& t : turns)
    if (t.contains("action") && t["action"].contains("q_values"))
      for (const auto& q : t["action"]["q_values"]) CHECK(std::abs(q.get<double>()) < kQBound);

  const auto& transitions = saved["replay"]["transitions"];
  REQUIRE(transitions.size() == 7);
  const double top = saved["input_ranges"]["max"][5].get<double>();
  // Transition 0 leads into the pasted answer's state, transition 1 starts from it.
  CHECK(transitions[0]["s2"][5].get<double>() == top);
  CHECK(transitions[1]["s"][5].get<double>() == top);
  for (const auto& t : transitions)
    for (const char* key : {"s", "s2"})
      for (std::size_t i = 0; i < 11; ++i) {
        CHECK(t[key][i].get<double>() >= saved["input_ranges"]["min"][i].get<double>());
        CHECK(t[key][i].get<double>() <= saved["input_ranges"]["max"][i].get<double>());
      }
  CHECK(count(out, "state[5]") == 1);
}

TEST_CASE("a typed session with two answers of a megabyte runs to its closing line and records both whole",
          "[policy][session][long]") {
  // The issue's size: a coachee who pastes a long text twice. Every stage the answer goes
  // through (the console, the record, the screen of the answer and of the line quoting it,
  // the summary, the policy's state) must keep within its deadline.
  TempDir dir;
  const std::string first = pasted_answer(1024 * 1024), second = pasted_answer(1024 * 1024 + 7);
  std::istringstream in(vita::test::kEightAnswers);
  std::string answers, line;
  for (int i = 0; std::getline(in, line); ++i) answers += (i == 1 ? first : i == 4 ? second : line) + "\n";
  const auto r = run_session(dir, "console.toml", answers);
  INFO(r.out.substr(0, 4000));
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("see you next week"));
  const fs::path record = only_record(dir);
  CHECK(read_json(record / "session.json")["end_reason"] == "completed");
  const auto turns = turns_of(record);
  REQUIRE(turns.size() == 8);
  CHECK(turns[1]["coachee_text"] == first);
  CHECK(turns[4]["coachee_text"] == second);
}

TEST_CASE("a corrupt coachee model, index or generic model stops vita run before the robot says a line",
          "[policy][model-file][session]") {
  TempDir dir;
  fs::create_directories(dir / "models");
  const std::string generic_text = [] {
    std::ifstream in(kConfigs / "models" / "generic.json", std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }();
  const json generic = json::parse(generic_text);
  const fs::path coachee = dir / "models" / "P01.json", index = dir / "models" / "index.json";
  const std::string listed = R"({"format": "vita-dqn-index", "version": 1, "coachees": {"P01": "P01.json"}})";

  struct Case {
    std::string name;
    fs::path file;        // the file that is wrong
    std::string content;  // what it holds
    std::string problem;  // what the error must say is wrong
    std::string extra = "";
  };
  json wrong_format = generic, wrong_shape = generic, no_ranges_max = generic;
  wrong_format["format"] = "vita-dqn-v0";
  wrong_shape["weights"][1]["b"] = {0.5, 0.25};
  no_ranges_max["input_ranges"].erase("max");
  std::string overflow = generic_text;
  overflow.replace(overflow.find("\"b\":[") + 5, 0, "1e999,");
  const std::vector<Case> cases = {
      {"truncated coachee model", coachee, generic_text.substr(0, generic_text.size() / 2), "parse error at line 1"},
      {"coachee model of another format", coachee, wrong_format.dump(), "format is \"vita-dqn-v0\""},
      {"coachee model with wrong layer sizes", coachee, wrong_shape.dump(), "'weights[1].b' must be an array of 64"},
      {"coachee model with a number out of range", coachee, overflow, "number overflow"},
      {"coachee model with half its input ranges", coachee, no_ranges_max.dump(), "missing 'input_ranges.max'"},
      {"truncated index", index, listed.substr(0, 40), "parse error at line 1"},
      {"index of another format", index, R"({"format": "vita-dqn", "version": 1, "coachees": {}})",
       "format is not \"vita-dqn-index\""},
      {"index listing a model that is gone", index, listed, "missing"},
      {"truncated generic model", dir / "generic.json", generic_text.substr(0, 1000), "parse error at line 1",
       "--set " + shell_quote("policy.model=\"" + (dir / "generic.json").string() + "\"")},
  };
  for (const auto& c : cases) {
    DYNAMIC_SECTION(c.name) {
      std::ofstream(c.file, std::ios::binary) << c.content;
      if (c.file == coachee) std::ofstream(index) << listed;
      const auto r = run_session(dir, "console.toml", vita::test::kEightAnswers, c.extra);
      INFO(r.out);
      CHECK(r.status != 0);
      CHECK_THAT(r.out, !Contains("coach:"));  // not one robot line
      CHECK_THAT(r.out, Contains(c.file.string()) && Contains(c.problem));
      CHECK_FALSE(fs::exists(dir / "records" / "P01"));  // the session never began
      std::ifstream in(c.file, std::ios::binary);
      std::stringstream now;
      now << in.rdbuf();
      CHECK(now.str() == c.content);  // left as it was, for the lab to look at
    }
  }
}
