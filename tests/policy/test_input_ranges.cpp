// The Q-network's input ranges: the box of states a model was trained on, stored in its
// file, and the clip that keeps every state the network sees or learns from inside it.
#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>
#include <vita_dqn/transitions.hpp>

#include <catch2/catch.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <cmath>
#include <limits>

namespace fs = std::filesystem;
namespace dqn = vita::dqn;
using nlohmann::json;
using vita::test::read_json;
using vita::test::TempDir;

namespace {

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd x(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double d : v) x[i++] = d;
  return x;
}

dqn::InputRanges box(Eigen::VectorXd lo, Eigen::VectorXd hi) {
  dqn::InputRanges r;
  r.min = std::move(lo);
  r.max = std::move(hi);
  return r;
}

}  // namespace

TEST_CASE("clipping moves only the values outside the range to its nearer bound and says which", "[policy][ranges]") {
  const auto r = box(vec({0, -1, 2}), vec({1, 1, 40}));
  Eigen::VectorXd x = vec({0.5, -7, 73000});
  const auto clipped = r.clip(x);
  CHECK(x == vec({0.5, -1, 40}));
  REQUIRE(clipped.size() == 2);
  CHECK(clipped[0].index == 1);
  CHECK(clipped[0].value == -7);
  CHECK(clipped[0].to == -1);
  CHECK(clipped[1].index == 2);
  CHECK(clipped[1].value == 73000);
  CHECK(clipped[1].to == 40);

  Eigen::VectorXd inside = vec({1, 1, 2});
  CHECK(r.clip(inside).empty());
  CHECK(inside == vec({1, 1, 2}));

  Eigen::VectorXd any = vec({1e300, -1e300});
  CHECK(dqn::InputRanges{}.clip(any).empty());  // a model without ranges (another state size)
  CHECK(any == vec({1e300, -1e300}));
}

TEST_CASE("the ranges a data set covers are the smallest box around its states and next states", "[policy][ranges]") {
  std::vector<dqn::Transition> data = {{vec({0, 5}), 0, 1.0, vec({1, 9}), false},
                                       {vec({-2, 6}), 1, 0.0, vec({0.5, 7}), true}};
  const auto r = dqn::InputRanges::covering(data);
  CHECK(r.min == vec({-2, 5}));
  CHECK(r.max == vec({1, 9}));
}

TEST_CASE("an agent's Q-values and replay buffer only ever see states inside its input ranges", "[policy][ranges]") {
  dqn::Agent a({}, {3, 8, 3}, 5);
  a.set_input_ranges(box(vec({0, 0, 0}), vec({1, 30, 10})));
  const Eigen::VectorXd huge = vec({1, 73000, 4}), at_bound = vec({1, 30, 4});
  CHECK(a.q_values(huge) == a.q_values(at_bound));
  CHECK(a.q_values(huge) == a.online().predict(at_bound));
  CHECK(a.greedy(huge) == a.greedy(at_bound));

  a.remember({huge, 1, 2.0, vec({-5, 0.5, 99}), false});
  REQUIRE(a.replay().size() == 1);
  CHECK(a.replay().at(0).state == at_bound);
  CHECK(a.replay().at(0).next_state == vec({0, 0.5, 10}));

  CHECK_THROWS_AS(a.set_input_ranges(box(vec({0, 0}), vec({1, 1}))), std::invalid_argument);
}

TEST_CASE("model files carry their input ranges, old files get the dialogue state's documented bounds",
          "[policy][ranges][model-file]") {
  TempDir dir;
  dqn::Agent a({}, {11, 8, 3}, 3);
  Eigen::VectorXd lo = Eigen::VectorXd::Zero(11), hi = Eigen::VectorXd::Ones(11);
  hi[5] = 36.5;
  hi[9] = 35;
  a.set_input_ranges(box(lo, hi));
  dqn::save_model(dir / "m.json", a, {});

  SECTION("written and read back") {
    const json doc = read_json(dir / "m.json");
    REQUIRE(doc.contains("input_ranges"));
    CHECK(doc["input_ranges"]["max"][5] == 36.5);
    for (bool training_state : {true, false}) {
      const auto loaded = dqn::load_model(dir / "m.json", {}, training_state, 0);
      CHECK(loaded.agent.input_ranges().min == lo);
      CHECK(loaded.agent.input_ranges().max == hi);
    }
  }

  SECTION("a file without them is clipped to the state's definition") {
    json doc = read_json(dir / "m.json");
    doc.erase("input_ranges");
    const auto loaded = dqn::model_from_json(doc, "old.json", {}, true, 0);
    const auto& bounds = dqn::dialogue_state_bounds();
    CHECK(loaded.agent.input_ranges().min == bounds.min);
    CHECK(loaded.agent.input_ranges().max == bounds.max);
    // The definition: one-hot exercise, silence / 10 and speech seconds, counts and windows, all >= 0.
    for (int i = 0; i < 4; ++i) CHECK((bounds.min[i] == 0 && bounds.max[i] == 1));
    for (int i = 4; i < 11; ++i) CHECK((bounds.min[i] == 0 && bounds.max[i] > 1));

    // Another state size has no documented bounds: nothing is clipped.
    dqn::Agent other({}, {4, 3}, 1);
    json small = dqn::model_to_json(other);
    small.erase("input_ranges");
    CHECK(dqn::model_from_json(small, "small.json", {}, true, 0).agent.input_ranges().empty());
  }

  SECTION("a replay buffer saved before the clip is clipped when loaded") {
    json doc = read_json(dir / "m.json");
    json s = std::vector<double>(11, 0.0), s2 = s;
    s2[5] = 78643.2;
    doc["replay"]["transitions"] = json::array({{{"s", s}, {"a", 1}, {"r", -2.0}, {"s2", s2}, {"done", false}}});
    const auto loaded = dqn::model_from_json(doc, "m.json", {}, true, 0);
    REQUIRE(loaded.agent.replay().size() == 1);
    CHECK(loaded.agent.replay().at(0).next_state[5] == 36.5);
    doc.erase("input_ranges");
    CHECK(dqn::model_from_json(doc, "m.json", {}, true, 0).agent.replay().at(0).next_state[5] ==
          dqn::dialogue_state_bounds().max[5]);
  }

  SECTION("bad ranges are errors naming the file and the field") {
    json doc = read_json(dir / "m.json");
    doc["input_ranges"]["max"][5] = -1;
    CHECK_THROWS_WITH(dqn::model_from_json(doc, "m.json", {}, true, 0), Catch::Contains("model file 'm.json'") &&
                                                                            Catch::Contains("input_ranges") &&
                                                                            Catch::Contains("[5]"));
    doc = read_json(dir / "m.json");
    doc["input_ranges"]["min"] = {0, 0};
    CHECK_THROWS_WITH(dqn::model_from_json(doc, "m.json", {}, true, 0),
                      Catch::Contains("'input_ranges.min' must be an array of 11 numbers"));
    doc = read_json(dir / "m.json");
    doc["input_ranges"]["max"][2] = "x";
    CHECK_THROWS_WITH(dqn::model_from_json(doc, "m.json", {}, true, 0),
                      Catch::Contains("'input_ranges.max[2]' must be a number"));
    doc = read_json(dir / "m.json");
    doc["input_ranges"].erase("min");
    CHECK_THROWS_WITH(dqn::model_from_json(doc, "m.json", {}, true, 0), Catch::Contains("missing 'input_ranges.min'"));
  }
}

TEST_CASE("training data are clipped to the dialogue state's bounds when read", "[policy][ranges][records]") {
  TempDir dir;
  const double huge = 73000;
  const auto file =
      dir.write("turns.jsonl", "{\"turn\": 0, \"state\": [1,0,0,0, 0.2," + std::to_string(huge) +
                                   ", 0,0,0, 1,0], \"action\": {\"action\": \"follow_up\"}, \"reward\": null}\n"
                                   "{\"turn\": 1, \"state\": [1,0,0,0, 0.3,12, 0,1,0, 2,0], \"reward\": 3.5, "
                                   "\"reward_for\": \"follow_up\"}\n");
  const auto set = dqn::load_session_turns(file);
  REQUIRE(set.transitions.size() == 1);
  const auto& bounds = dqn::dialogue_state_bounds();
  CHECK(set.transitions[0].state[5] == bounds.max[5]);
  CHECK(set.transitions[0].next_state[5] == 12);
  CHECK(set.clipped == 1);
  CHECK_THAT(set.clipped_example, Catch::Contains("state[5]") && Catch::Contains("73000"));

  const auto csv = dir.write("t.csv",
                             "s0,s1,s2,s3,s4,s5,s6,s7,s8,s9,s10,action,reward,n0,n1,n2,n3,n4,n5,n6,n7,n8,n9,n10,done\n"
                             "0,1,0,0,0.4,12.5,1,1,0,5,0,1,-1.2,0,1,0,0,-3,20,1,2,0,6,0,0\n");
  const auto from_csv = dqn::load_transitions(csv);
  REQUIRE(from_csv.transitions.size() == 1);
  CHECK(from_csv.transitions[0].next_state[4] == 0);
  CHECK(from_csv.clipped == 1);
}
