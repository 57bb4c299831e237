// The built policy.dqn and policy.scripted plugins answering `decide` as the session calls
// it: frozen and adaptive modes, per-coachee model files, errors naming files, forced repair.
#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/vita.hpp>
#include <vita_atomic_file/write.hpp>
#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>

#include <catch2/catch.hpp>
#include <vita_test/plugin_node.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <algorithm>
#include <fstream>
#include <optional>
#include <sstream>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>
#include <csignal>

namespace fs = std::filesystem;
using nlohmann::json;
using vita::test::read_json;
using vita::test::TempDir;

namespace {

std::shared_ptr<vita::Node> make_node(const std::string& plugin, const json& params) {
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  return vita::test::configured_node(registry, plugin, params);
}

std::vector<double> state(int exercise, double speech = 5.0, double turns = 0) {
  std::vector<double> s(11, 0.0);
  s[static_cast<std::size_t>(exercise)] = 1.0;
  s[4] = 0.3;
  s[5] = speech;
  s[6] = turns;
  s[9] = turns;
  return s;
}

vita::Message request(const std::string& coachee, int turn, const std::vector<double>& s, std::optional<double> reward,
                      std::optional<std::string> forced = std::nullopt, bool end = false) {
  vita::msg::Record r;
  r.fields = {{"coachee", coachee},
              {"week", 1},
              {"turn", turn},
              {"state", s},
              {"reward", reward ? json(*reward) : json(nullptr)},
              {"forced", forced ? json(*forced) : json(nullptr)},
              {"end", end}};
  return r.to_message();
}

vita::msg::DialogueAction decide(vita::Node& node, const vita::Message& req) {
  vita::testing::RecordingContext ctx;
  return vita::msg::DialogueAction::from_message(node.on_request(ctx, "decide", req));
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

vita::dqn::Agent load(const fs::path& p) { return vita::dqn::load_model(p, {}, true, 0).agent; }

Eigen::VectorXd vec(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

// A generic model with known weights.
fs::path write_generic(const TempDir& dir) {
  vita::dqn::Agent a({}, {11, 8, 3}, 99);
  const fs::path file = dir / "generic.json";
  vita::dqn::save_model(file, a, {{"purpose", "test"}});
  return file;
}

json adaptive_params(const TempDir& dir, const fs::path& generic) {
  fs::create_directories(dir / "coachees");
  return {{"mode", "adaptive"}, {"model", generic.string()}, {"coachee_models", (dir / "coachees").string()},
          {"epsilon", 0.0},     {"updates_per_turn", 3},     {"lr", 0.01}};
}

}  // namespace

TEST_CASE("policy.dqn frozen: greedy on the generic model, which never changes", "[policy][dqn]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);
  const std::string before = read_text(generic);
  auto node = make_node("policy.dqn", {{"model", generic.string()}, {"epsilon", 1.0}});
  const auto model = load(generic);
  for (int turn = 0; turn < 6; ++turn) {
    const auto s = state(turn % 4, 3.0 * turn, turn);
    const auto a = decide(*node, request("P01", turn, s, turn == 0 ? std::nullopt : std::optional<double>(4.0)));
    CHECK(a.reason == "greedy");  // frozen never explores, whatever epsilon says
    CHECK_FALSE(a.forced);
    REQUIRE(a.q_values.size() == 3);
    const Eigen::VectorXd q = model.q_values(vec(s));
    for (int i = 0; i < 3; ++i) CHECK(a.q_values[static_cast<std::size_t>(i)] == Approx(q[i]));
    CHECK(a.index == model.greedy(vec(s)));
  }
  decide(*node, request("P01", 7, state(0), 1.0, std::nullopt, true));
  CHECK(read_text(generic) == before);
  CHECK(fs::directory_iterator(dir.path()) != fs::directory_iterator());
  std::size_t files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path())) ++files;
  CHECK(files == 1);  // nothing written next to the model
}

TEST_CASE("policy.dqn honours a forced repair", "[policy][dqn]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);
  for (const std::string mode : {"frozen", "adaptive"}) {
    DYNAMIC_SECTION(mode) {
      json params = adaptive_params(dir, generic);
      params["mode"] = mode;
      auto node = make_node("policy.dqn", params);
      decide(*node, request("P07", 1, state(1), std::nullopt));
      const auto a = decide(*node, request("P07", 2, state(1), 2.0, std::string("repair")));
      CHECK(a.action == "repair");
      CHECK(a.index == 3);
      CHECK(a.forced);
      CHECK(a.reason == "forced");
      CHECK(a.q_values.size() == 3);
      if (mode == "adaptive") {
        // The reward after a repair credits no Q output: nothing is stored for it.
        const std::size_t before = load(dir / "coachees" / "P07.json").replay().size();
        decide(*node, request("P07", 3, state(1), -3.0));
        CHECK(load(dir / "coachees" / "P07.json").replay().size() == before);
      }
    }
  }
}

TEST_CASE("policy.dqn adaptive: per-coachee model saved every turn and continued next session", "[policy][dqn]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);
  const auto params = adaptive_params(dir, generic);
  const fs::path file = dir / "coachees" / "P01.json";
  const auto model = load(generic);

  auto node = make_node("policy.dqn", params);
  // First session: starts from the generic model.
  const auto s0 = state(1, 4.0, 0);
  const auto a0 = decide(*node, request("P01", 1, s0, std::nullopt));
  REQUIRE(fs::exists(file));
  const auto after0 = load(file);
  CHECK(after0.online().params() == model.online().params());
  CHECK(after0.decisions() == 1);
  CHECK(after0.replay().size() == 0);
  const Eigen::VectorXd q0 = model.q_values(vec(s0));
  for (int i = 0; i < 3; ++i) CHECK(a0.q_values[static_cast<std::size_t>(i)] == Approx(q0[i]));
  const json index = read_json(dir / "coachees" / "index.json");
  CHECK(index["format"] == "vita-dqn-index");
  CHECK(index["coachees"]["P01"] == "P01.json");

  // A rewarded turn: the transition is stored and learned from; the file changes.
  decide(*node, request("P01", 2, state(1, 12.0, 1), 6.5));
  const auto after1 = load(file);
  CHECK(after1.online().params() != after0.online().params());
  CHECK(after1.replay().size() == 1);
  CHECK(after1.replay().at(0).reward == 6.5);
  CHECK(after1.replay().at(0).action == a0.index);
  CHECK_FALSE(after1.replay().at(0).done);
  CHECK(after1.decisions() == 2);
  CHECK(after1.updates() == 3);  // updates_per_turn

  // The end closes the session with a terminal transition.
  decide(*node, request("P01", 3, state(1, 2.0, 2), -4.0, std::nullopt, true));
  const auto closed = load(file);
  REQUIRE(closed.replay().size() == 2);
  CHECK(closed.replay().at(1).done);
  CHECK(closed.decisions() == 2);
  CHECK(closed.updates() == 6);
  CHECK(read_json(file)["metadata"]["sessions"] == 1);

  // Next week, a fresh node: continues from the saved weights, not the generic model.
  auto next = make_node("policy.dqn", params);
  const auto s1 = state(2, 7.0, 0);
  const auto b0 = decide(*next, request("P01", 1, s1, std::nullopt));
  const Eigen::VectorXd q1 = closed.q_values(vec(s1));
  for (int i = 0; i < 3; ++i) CHECK(b0.q_values[static_cast<std::size_t>(i)] == Approx(q1[i]));
  CHECK(q1 != model.q_values(vec(s1)));
  const auto reloaded = load(file);
  CHECK(reloaded.decisions() == 3);
  CHECK(reloaded.replay().size() == 2);
  CHECK(read_json(file)["metadata"]["sessions"] == 2);

  // Another coachee still starts from the generic model.
  const auto c0 = decide(*next, request("P02", 1, s1, std::nullopt));
  const Eigen::VectorXd qg = model.q_values(vec(s1));
  for (int i = 0; i < 3; ++i) CHECK(c0.q_values[static_cast<std::size_t>(i)] == Approx(qg[i]));
  CHECK(read_json(dir / "coachees" / "index.json")["coachees"].size() == 2);
  // Saving leaves no temporary files behind.
  for (const auto& e : fs::directory_iterator(dir / "coachees"))
    CHECK(e.path().filename().string().find(".tmp") == std::string::npos);
}

TEST_CASE("policy.dqn adaptive: exploration is deterministic for a seed", "[policy][dqn]") {
  auto run = [](long long seed) {
    TempDir dir;
    const fs::path generic = write_generic(dir);
    auto params = adaptive_params(dir, generic);
    params["epsilon"] = 0.5;
    params["seed"] = seed;
    auto node = make_node("policy.dqn", params);
    std::vector<std::string> out;
    for (int turn = 0; turn < 12; ++turn) {
      const auto a = decide(*node, request("P03", turn, state(turn % 4, turn, turn),
                                           turn == 0 ? std::nullopt : std::optional<double>(turn % 3 - 1.0)));
      out.push_back(a.action + "/" + a.reason);
    }
    return out;
  };
  const auto a = run(5), b = run(5), c = run(6);
  CHECK(a == b);
  CHECK(a != c);
  CHECK(std::count_if(a.begin(), a.end(), [](const std::string& s) { return s.find("explore") != std::string::npos; }) >
        0);
}

TEST_CASE("policy.dqn: missing, corrupt and unknown-version model files are errors naming the file", "[policy][dqn]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);

  SECTION("generic model missing or corrupt: ConfigError at configure") {
    const std::string missing = (dir / "nope.json").string();
    const std::string m = message_of([&] { make_node("policy.dqn", {{"model", missing}}); });
    CHECK_THAT(m, Catch::Contains(missing) && Catch::Contains("does not exist"));
    CHECK_THROWS_AS(make_node("policy.dqn", {{"model", missing}}), vita::ConfigError);
    const auto bad = dir.write("bad.json", "{\"format\": \"vita-dqn\", \"version\": 1, \"layers\": [11, ");
    CHECK_THAT(message_of([&] {
                 make_node("policy.dqn", {{"model", bad.string()}});
               }),
               Catch::Contains(bad.string()) && Catch::Contains("not valid JSON"));
    json doc = read_json(generic);
    doc["version"] = 2;
    const auto v2 = dir.write("v2.json", doc.dump());
    CHECK_THAT(message_of([&] {
                 make_node("policy.dqn", {{"model", v2.string()}});
               }),
               Catch::Contains(v2.string()) && Catch::Contains("unknown format version 2"));
    doc = read_json(generic);
    doc["weights"][1]["b"] = {0.1};
    const auto shape = dir.write("shape.json", doc.dump());
    CHECK_THAT(message_of([&] {
                 make_node("policy.dqn", {{"model", shape.string()}});
               }),
               Catch::Contains(shape.string()) && Catch::Contains("weights[1].b"));
    vita::dqn::Agent small({}, {4, 3}, 1);
    vita::dqn::save_model(dir / "small.json", small, {});
    CHECK_THAT(message_of([&] {
                 make_node("policy.dqn", {{"model", (dir / "small.json").string()}});
               }),
               Catch::Contains("needs 11 and 3"));
  }

  SECTION("adaptive mode needs an existing coachee_models directory") {
    CHECK_THAT(message_of([&] {
                 make_node("policy.dqn", {{"model", generic.string()}, {"mode", "adaptive"}});
               }),
               Catch::Contains("coachee_models"));
    CHECK_THAT(
        message_of([&] {
          make_node("policy.dqn",
                    {{"model", generic.string()}, {"mode", "adaptive"}, {"coachee_models", (dir / "absent").string()}});
        }),
        Catch::Contains((dir / "absent").string()) && Catch::Contains("does not exist"));
    CHECK_FALSE(std::filesystem::exists(dir / "absent"));
  }

  SECTION("create_models_dir makes a missing coachee_models directory, parents included") {
    const auto models = dir / "made" / "coachee-models";
    make_node("policy.dqn", {{"model", generic.string()},
                             {"mode", "adaptive"},
                             {"coachee_models", models.string()},
                             {"create_models_dir", true}});
    CHECK(std::filesystem::is_directory(models));
  }

  SECTION("a coachee's corrupt or unknown-version file stops the node at configure, naming it") {
    // Found before the session begins, not at the coachee's first decision after four lines.
    const auto params = adaptive_params(dir, generic);
    const auto corrupt = dir.write("coachees/P05.json", "{\"format\": \"vita-dqn\", \"vers");
    std::string m = message_of([&] { make_node("policy.dqn", params); });
    CHECK_THAT(m, Catch::Contains(corrupt.string()) && Catch::Contains("not valid JSON"));
    CHECK_THROWS_AS(make_node("policy.dqn", params), vita::ConfigError);
    CHECK(read_text(corrupt) == "{\"format\": \"vita-dqn\", \"vers");  // never overwritten by a fresh start
    fs::remove(corrupt);

    json doc = read_json(generic);
    doc["version"] = 7;
    const auto future = dir.write("coachees/P06.json", doc.dump());
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }),
               Catch::Contains(future.string()) && Catch::Contains("unknown format version 7"));
    fs::remove(future);
    doc["version"] = 1;
    doc["format"] = "something-else";
    const auto other = dir.write("coachees/P08.json", doc.dump());
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }),
               Catch::Contains(other.string()) && Catch::Contains("format"));
    fs::remove(other);
    vita::dqn::Agent small({}, {4, 3}, 1);
    vita::dqn::save_model(dir / "coachees" / "P10.json", small, {});
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }),
               Catch::Contains((dir / "coachees" / "P10.json").string()) && Catch::Contains("needs 11 and 3"));
    fs::remove(dir / "coachees" / "P10.json");
    // Files that are not coachee models are left alone.
    dir.write("coachees/notes.txt", "not a model");
    dir.write("coachees/.hidden.json", "{");
    make_node("policy.dqn", params);
  }

  SECTION("a coachee listed in the index whose file is gone stops the node at configure") {
    const auto params = adaptive_params(dir, generic);
    {
      auto node = make_node("policy.dqn", params);
      decide(*node, request("P09", 1, state(0), std::nullopt));
    }
    const fs::path file = dir / "coachees" / "P09.json";
    REQUIRE(fs::exists(file));
    fs::remove(file);
    const std::string m = message_of([&] { make_node("policy.dqn", params); });
    CHECK_THAT(m, Catch::Contains(file.string()) && Catch::Contains("missing") &&
                      Catch::Contains((dir / "coachees" / "index.json").string()));
    CHECK_FALSE(fs::exists(file));
  }

  SECTION("a model this process wrote is checked again once it has changed") {
    // Nodes of one process skip files they checked or wrote (vita simulate configures one
    // per session), but not once the file has changed since.
    const auto params = adaptive_params(dir, generic);
    {
      auto node = make_node("policy.dqn", params);
      decide(*node, request("P12", 1, state(0), std::nullopt));
    }
    make_node("policy.dqn", params);
    const fs::path file = dir / "coachees" / "P12.json";
    const std::string text = read_text(file);
    std::ofstream(file, std::ios::binary | std::ios::trunc) << text.substr(0, text.size() / 3);
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }),
               Catch::Contains(file.string()) && Catch::Contains("not valid JSON"));
  }

  SECTION("an index entry that does not name the coachee's file is a configuration error") {
    auto params = adaptive_params(dir, generic);
    const auto idx =
        dir.write("coachees/index.json", R"({"format": "vita-dqn-index", "version": 1, "coachees": {"P01": 7}})");
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }),
               Catch::Contains(idx.string()) && Catch::Contains("'coachees.P01'") && Catch::Contains("P01.json"));
  }

  SECTION("a corrupt index is a configuration error") {
    auto params = adaptive_params(dir, generic);
    const auto idx = dir.write("coachees/index.json", "[1, 2");
    CHECK_THAT(message_of([&] { make_node("policy.dqn", params); }), Catch::Contains(idx.string()));
  }
}

TEST_CASE("policy.dqn: bad decide requests are reported", "[policy][dqn]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);
  auto node = make_node("policy.dqn", adaptive_params(dir, generic));
  CHECK_THAT(message_of([&] {
               decide(*node, request("P01", 1, {1, 2, 3}, std::nullopt));
             }),
             Catch::Contains("'state' must be an array of 11 numbers"));
  CHECK_THAT(message_of([&] { decide(*node, request("P01", 1, state(0), std::nullopt, std::string("dance"))); }),
             Catch::Contains("'forced'") && Catch::Contains("dance"));
  CHECK_THAT(message_of([&] { decide(*node, request("../etc", 1, state(0), std::nullopt)); }),
             Catch::Contains("cannot name a model file"));
  CHECK_THAT(message_of([&] { decide(*node, request("", 1, state(0), std::nullopt)); }), Catch::Contains("coachee"));
  CHECK_THAT(message_of([&] { decide(*node, request("index", 1, state(0), std::nullopt)); }),
             Catch::Contains("reserved"));
}

TEST_CASE("policy.scripted plays its sequence, honours forced, restarts per session", "[policy][scripted]") {
  auto node = make_node("policy.scripted", {{"sequence", {"follow_up", "summarise", "new_episode"}}});
  std::vector<std::string> got;
  got.push_back(decide(*node, request("P01", 1, state(0), std::nullopt)).action);
  for (int t = 2; t <= 5; ++t) got.push_back(decide(*node, request("P01", t, state(0), 1.0)).action);
  CHECK(got == std::vector<std::string>{"follow_up", "summarise", "new_episode", "follow_up", "summarise"});

  const auto forced = decide(*node, request("P01", 6, state(0), 1.0, std::string("repair")));
  CHECK(forced.action == "repair");
  CHECK(forced.index == 3);
  CHECK(forced.forced);
  CHECK(forced.reason == "forced");
  const auto resumed = decide(*node, request("P01", 7, state(0), 1.0));
  CHECK(resumed.action == "new_episode");  // the script did not advance for the repair
  CHECK(resumed.reason == "script");
  CHECK(resumed.q_values.empty());

  // Another session (first decision has no reward) starts at the top again.
  CHECK(decide(*node, request("P01", 1, state(1), std::nullopt)).action == "follow_up");

  auto hold = make_node("policy.scripted", {{"sequence", {"summarise", "new_episode"}}, {"after_end", "hold"}});
  std::vector<std::string> held;
  held.push_back(decide(*hold, request("P02", 1, state(0), std::nullopt)).action);
  for (int t = 2; t <= 4; ++t) held.push_back(decide(*hold, request("P02", t, state(0), 0.0)).action);
  CHECK(held == std::vector<std::string>{"summarise", "new_episode", "new_episode", "new_episode"});

  CHECK_THAT(message_of([&] {
               make_node("policy.scripted", {{"sequence", {"summarise", "hug"}}});
             }),
             Catch::Contains("sequence[1]") && Catch::Contains("hug"));
  CHECK_THROWS_AS(make_node("policy.scripted", {{"sequence", {"repair"}}}), vita::ConfigError);
}

namespace {

// Replaces `file` with `content` in a child process whose files may not grow beyond
// `limit` bytes (RLIMIT_FSIZE), as a full disk or a quota would stop it. With SIGXFSZ
// ignored the write fails with EFBIG; otherwise the signal kills the child mid-write.
// Returns the child's exit code (0: the writer threw naming the file), or -signal.
int write_with_size_limit(const fs::path& file, const std::string& content, rlim_t limit, bool survive) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (survive) std::signal(SIGXFSZ, SIG_IGN);
    const rlimit lim{limit, limit};
    ::setrlimit(RLIMIT_FSIZE, &lim);
    try {
      vita::atomic_file::write_file(file, content);
    } catch (const std::exception& e) {
      const std::string m = e.what();
      ::_exit(m.find(file.string()) != std::string::npos && m.find("File too large") != std::string::npos ? 0 : 3);
    }
    ::_exit(1);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace

TEST_CASE("a model write that fails part-way leaves the old file whole and no partial file", "[policy][model-file]") {
  TempDir dir;
  const fs::path generic = write_generic(dir);
  const fs::path models = dir / "coachees", file = models / "P01.json";
  fs::create_directories(models);
  {
    auto node = make_node("policy.dqn", adaptive_params(dir, generic));
    decide(*node, request("P01", 1, state(0), std::nullopt));
  }
  const std::string before = read_text(file);
  REQUIRE(before.size() > 4096);
  const std::string bigger = before + std::string(before.size(), ' ');

  SECTION("the write fails (EFBIG): an error naming the file, the temporary file removed") {
    CHECK(write_with_size_limit(file, bigger, 4096, true) == 0);
    CHECK(read_text(file) == before);
    CHECK(names_in(models) == std::vector<std::string>{"P01.json", "index.json"});
  }

  SECTION("the writer is killed mid-write: the model is intact and the next node clears the leftover") {
    CHECK(write_with_size_limit(file, bigger, 4096, false) == -SIGXFSZ);
    CHECK(read_text(file) == before);
    REQUIRE(names_in(models).size() == 3);  // the killed writer's temporary file
    auto node = make_node("policy.dqn", adaptive_params(dir, generic));
    CHECK(names_in(models) == std::vector<std::string>{"P01.json", "index.json"});
    CHECK(decide(*node, request("P01", 1, state(0), std::nullopt)).q_values.size() == 3);
    CHECK(load(file).decisions() == 2);  // continued from the intact file
  }
}
