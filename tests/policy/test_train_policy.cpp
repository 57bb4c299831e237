// `vita train-policy` through the real binary: trains from the CSV fixture, reports the
// held-out TD error, writes a model that policy.dqn loads; bad data names file and line.
#include <vita_dqn/model_file.hpp>

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <algorithm>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;

namespace {

const fs::path kFixtures = fs::path(VITA_SOURCE_DIR) / "tests" / "fixtures" / "policy";

vita::test::CommandResult train(const std::string& args) {
  return run_command(std::string(VITA_EXE) + " train-policy " + args);
}

std::string csv_header() {
  std::string h;
  for (int i = 0; i < 11; ++i) h += "s" + std::to_string(i) + ",";
  h += "action,reward,";
  for (int i = 0; i < 11; ++i) h += "n" + std::to_string(i) + ",";
  return h + "done\n";
}

}  // namespace

TEST_CASE("vita train-policy trains a loadable model from the CSV fixture", "[policy][cli]") {
  TempDir dir;
  const fs::path model = dir / "generic.json";
  for (const std::string algo : {"dqn", "ddqn", "nfq"}) {
    DYNAMIC_SECTION(algo) {
      const auto r = train(shell_quote((kFixtures / "transitions.csv").string()) + " --algo " + algo + " --out " +
                           shell_quote(model.string()) + " --epochs 3 --hidden 16,8 --seed 4 --holdout 0.25");
      INFO(r.out);
      REQUIRE(r.status == 0);
      CHECK_THAT(r.out, Catch::Contains("84 transitions"));
      CHECK_THAT(r.out, Catch::Contains("63 for training, 21 held out"));
      CHECK_THAT(r.out, Catch::Contains("epoch 1/3") && Catch::Contains("epoch 3/3"));
      CHECK_THAT(r.out, Catch::Contains("held-out TD error: huber "));
      const auto loaded = vita::dqn::load_model(model, {}, true, 0);
      CHECK(loaded.agent.state_dim() == 11);
      CHECK(loaded.agent.actions() == 3);
      CHECK(loaded.agent.online().sizes() == std::vector<int>{11, 16, 8, 3});
      CHECK(loaded.agent.replay().size() == 0);  // a generic model carries no replay
      CHECK(loaded.metadata["created_by"] == "vita train-policy");
      CHECK(loaded.metadata["holdout"] == 21);
      CHECK(loaded.metadata.contains("holdout_td_huber"));
    }
  }
}

TEST_CASE("vita train-policy is deterministic for a seed", "[policy][cli]") {
  TempDir dir;
  const std::string data = shell_quote((kFixtures / "transitions.csv").string());
  REQUIRE(train(data + " --out " + shell_quote((dir / "a.json").string()) + " --epochs 2 --seed 9 --quiet").status ==
          0);
  REQUIRE(train(data + " --out " + shell_quote((dir / "b.json").string()) + " --epochs 2 --seed 9 --quiet").status ==
          0);
  const auto a = vita::dqn::load_model(dir / "a.json", {}, true, 0).agent;
  const auto b = vita::dqn::load_model(dir / "b.json", {}, true, 0).agent;
  CHECK(a.online().params() == b.online().params());
}

TEST_CASE("vita train-policy reports bad data with file and line", "[policy][cli]") {
  TempDir dir;
  const std::string out = " --out " + shell_quote((dir / "m.json").string());

  auto r = train(shell_quote((kFixtures / "bad_columns.csv").string()) + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("bad_columns.csv:4: expected 25 columns, got 24"));
  r = train(shell_quote((kFixtures / "bad_action.csv").string()) + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("bad_action.csv:3: column action: 3 is out of range 0..2"));

  std::string row;
  for (int i = 0; i < 25; ++i) row += (i ? "," : "") + std::string(i == 11 ? "1" : i == 24 ? "0" : "0.5");
  const auto nan = dir.write("nan.csv", csv_header() + row + "\n\n" + row.substr(0, row.find(',')) + ",nan" +
                                            row.substr(row.find(',', row.find(',') + 1)) + "\n");
  r = train(shell_quote(nan.string()) + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("nan.csv:4: column s1: 'nan' is not a finite number"));

  const auto header = dir.write("header.csv", "s0,s1,action,reward,n0,done\n");
  r = train(shell_quote(header.string()) + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("header.csv:1: header must be s0,s1,action,reward,n0,n1,done"));

  r = train(shell_quote((dir / "absent.csv").string()) + out);
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("absent.csv: no such file"));
  CHECK_FALSE(fs::exists(dir / "m.json"));
}

TEST_CASE("vita train-policy reads session-record JSON lines", "[policy][cli]") {
  TempDir dir;
  std::string lines = "{\"type\": \"session_start\", \"coachee\": \"P01\"}\n";
  const std::string s = "[1,0,0,0,0.2,5,0,0,0,1,0]", n = "[1,0,0,0,0.3,9,1,0,0,2,0]";
  for (int i = 0; i < 6; ++i)
    lines += "{\"type\": \"turn\", \"state\": " + s + ", \"action\": \"" +
             std::string(i % 2 ? "follow_up" : "summarise") + "\", \"reward\": " + std::to_string(i) +
             ", \"next_state\": " + n + ", \"done\": " + (i == 5 ? "true" : "false") + "}\n";
  lines += "{\"type\": \"turn\", \"state\": " + s + ", \"action\": \"repair\", \"reward\": 0, \"next_state\": " + n +
           ", \"done\": false}\n";
  const auto good = dir.write("log.jsonl", lines);
  auto r = train(shell_quote(good.string()) + " --out " + shell_quote((dir / "m.json").string()) + " --epochs 2");
  INFO(r.out);
  CHECK(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("6 transitions") && Catch::Contains("2 line(s) skipped"));

  const auto bad =
      dir.write("bad.jsonl", lines + "{\"type\": \"turn\", \"state\": " + s +
                                 ", \"action\": 1, \"reward\": null, \"next_state\": " + n + ", \"done\": false}\n");
  r = train(shell_quote(bad.string()) + " --out " + shell_quote((dir / "m2.json").string()));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Catch::Contains("bad.jsonl:9: 'reward' must be a finite number"));
}

TEST_CASE("vita train-policy usage errors exit 2", "[policy][cli]") {
  const std::string data = shell_quote((kFixtures / "transitions.csv").string());
  CHECK(train(data).status == 2);
  CHECK(train(data + " --out x.json --algo sarsa").status == 2);
  CHECK(train(data + " --out x.json --hidden 64,,8").status == 2);
  CHECK(train(data + " --out x.json --holdout 1.5").status == 2);
  CHECK(train("--out x.json").status == 2);
  const auto help = train("--help");
  CHECK(help.status == 0);
  CHECK_THAT(help.out, Catch::Contains("Exit codes"));
}

TEST_CASE("a model trained by vita train-policy picks each exercise's best action", "[policy][cli][learning]") {
  // In the fixture, follow_up pays best in savouring and gratitude, summarise in
  // accomplishment, new_episode in optimism (see tests/fixtures/policy/README.md).
  TempDir dir;
  const fs::path model = dir / "m.json";
  const auto r = train(shell_quote((kFixtures / "transitions.csv").string()) + " --out " + shell_quote(model.string()) +
                       " --epochs 150 --seed 2 --quiet");
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto agent = vita::dqn::load_model(model, {}, true, 0).agent;
  const int best[4] = {1, 1, 0, 2};
  for (int ex = 0; ex < 4; ++ex) {
    Eigen::VectorXd s = Eigen::VectorXd::Zero(11);
    s[ex] = 1.0;
    s.tail(7) << 0.5, 15, 1, 1, 1, 3, 0;
    INFO("exercise " << ex << " Q " << agent.q_values(s).transpose());
    CHECK(agent.greedy(s) == best[ex]);
  }
}

TEST_CASE("vita train-policy records the input ranges of its data, clipped to and widened to the state's bounds",
          "[policy][cli][ranges]") {
  // The fixture's transitions, with one next state of a pasted answer (state[5] = 73000 s).
  std::ifstream in(kFixtures / "transitions.csv");
  std::string text, line;
  std::getline(in, line);
  text = line + "\n";
  std::vector<double> lo(11, 1e300), hi(11, -1e300);
  bool first = true;
  for (; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<double> cells;
    std::stringstream row(line);
    for (std::string c; std::getline(row, c, ',');) cells.push_back(std::stod(c));
    REQUIRE(cells.size() == 25);
    if (first) {
      cells[13 + 5] = 73000;  // n5
      first = false;
    }
    std::string out;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const bool whole = i == 11 || i == 24;  // the action index and done
      out += (i ? "," : "") + (whole ? std::to_string(static_cast<int>(cells[i])) : std::to_string(cells[i]));
    }
    text += out + "\n";
    for (std::size_t i = 0; i < 11; ++i)
      for (double v : {cells[i], std::min(cells[13 + i], 120.0)}) {  // 120 s: the documented speech bound
        lo[i] = std::min(lo[i], v);
        hi[i] = std::max(hi[i], v);
      }
  }
  TempDir dir;
  const auto data = dir.write("pasted.csv", text);
  const auto r = train(shell_quote(data.string()) + " --out " + shell_quote((dir / "m.json").string()) +
                       " --epochs 2 --hidden 8 --quiet");
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Catch::Contains("1 state value") && Catch::Contains("state[5]") && Catch::Contains("73000"));
  const auto model = vita::dqn::load_model(dir / "m.json", {}, true, 0);
  const auto& ranges = model.agent.input_ranges();
  REQUIRE(ranges.size() == 11);
  // The data's box, widened to the state's documented bounds: a model trained on short answers
  // and no ruptures still takes a minute of speech and a rupture count as they are.
  const auto& bounds = vita::dqn::dialogue_state_bounds();
  for (int i = 0; i < 11; ++i) {
    CHECK(ranges.min[i] == Approx(std::min(lo[static_cast<std::size_t>(i)], bounds.min[i])));
    CHECK(ranges.max[i] == Approx(std::max(hi[static_cast<std::size_t>(i)], bounds.max[i])));
  }
  CHECK(ranges.max[5] == 120);
  CHECK(ranges.max[10] == 360);
}
