// Simulated studies as a lab runs them: the real `vita simulate` with the shipped study,
// personas, sentence banks and pipelines, and the records and summary read back.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using vita::test::turns_of;
using Catch::Contains;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kConfigs = fs::path(VITA_SOURCE_DIR) / "configs";
const fs::path kStudy = kConfigs / "studies" / "default.toml";

vita::test::CommandResult simulate(const std::string& args) {
  return run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " simulate " + args);
}

std::vector<double> all_rewards(const json& summary) {
  std::vector<double> r;
  for (const auto& s : summary["sessions"])
    for (const auto& x : s["rewards"]) r.push_back(x.get<double>());
  return r;
}

}  // namespace

TEST_CASE("a simulated week runs whole sessions and records them like real ones", "[simulation]") {
  TempDir dir;
  const auto out = dir / "sim";
  const auto r = simulate("--study " + shell_quote(kStudy.string()) +
                          " --policy prescripted --coachees 3 --weeks 2 --seed 5 --out " + shell_quote(out.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("prescripted") && Contains("sessions/s"));

  const json summary = read_json(out / "summary.json");
  REQUIRE(summary["sessions"].size() == 6);
  CHECK(summary["personas"]["S01"] == "storyteller");
  CHECK(summary["personas"]["S02"] == "reflector");
  CHECK(summary["personas"]["S03"] == "elaborator");
  REQUIRE(summary["per_week"].size() == 2);

  for (const auto& s : summary["sessions"]) {
    INFO(s.dump());
    CHECK(s["completed"] == true);
    // 8 answers: 7 rewarded decisions (the first answer has no previous action).
    CHECK(s["rewards"].size() == 7);
    const fs::path record = s["record_dir"].get<std::string>();
    const json meta = read_json(record / "session.json");
    CHECK(meta["end_reason"] == "completed");
    CHECK(meta["week"] == s["week"]);
    const auto turns = turns_of(record);
    REQUIRE(turns.size() == 8);
    for (const auto& t : turns) {
      CHECK(t["measured"] == "simulated");
      CHECK_FALSE(t["coachee_text"].get<std::string>().empty());
      REQUIRE(t["valence"].is_number());
      CHECK(t["reward_terms"]["fv_from_valence"] == true);
    }
    // The session's clock follows the simulated one: eight answers and a dozen robot lines
    // take minutes, so the last state counts many 10 s rupture windows (real time: < 1 s).
    const auto& last_state = turns.back()["state"];
    CHECK(last_state[9].get<double>() + last_state[10].get<double>() >= 12);
    // The pre-scripted policy's actions, in order.
    CHECK(turns[1]["action"]["action"] == "summarise");
  }
  CHECK(turns_of(summary["sessions"][0]["record_dir"].get<std::string>())[0]["action"]["action"] == "follow_up");
}

TEST_CASE("the same seed gives the same study, another seed another one", "[simulation]") {
  TempDir dir;
  auto run = [&](const std::string& name, int seed) {
    const auto out = dir / name;
    const auto r = simulate("--study " + shell_quote(kStudy.string()) +
                            " --policy prescripted --coachees 2 --weeks 1 --quiet --seed " + std::to_string(seed) +
                            " --out " + shell_quote(out.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
    return read_json(out / "summary.json");
  };
  const json a = run("a", 3), b = run("b", 3), c = run("c", 4);
  CHECK(all_rewards(a) == all_rewards(b));
  CHECK(all_rewards(a) != all_rewards(c));
  const auto text_a = turns_of(a["sessions"][0]["record_dir"].get<std::string>());
  const auto text_b = turns_of(b["sessions"][0]["record_dir"].get<std::string>());
  REQUIRE(text_a.size() == text_b.size());
  for (std::size_t i = 0; i < text_a.size(); ++i) CHECK(text_a[i]["coachee_text"] == text_b[i]["coachee_text"]);
}

TEST_CASE("personas' preferences show in their rewards", "[simulation]") {
  // Under one fixed script, the storyteller (who likes new episodes) and the reflector (who
  // likes summaries) answer each action as their persona file says.
  TempDir dir;
  const auto out = dir / "sim";
  const auto r =
      simulate("--study " + shell_quote(kStudy.string()) +
               " --policy random --coachees 9 --weeks 1 --quiet --seed 2 --out " + shell_quote(out.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  std::map<std::string, std::map<std::string, std::vector<double>>> by;  // persona -> action -> reward
  const json summary = read_json(out / "summary.json");
  for (const auto& s : summary["sessions"])
    for (const auto& t : turns_of(s["record_dir"].get<std::string>()))
      if (t["reward"].is_number()) by[s["persona"]][t["reward_for"]].push_back(t["reward"].get<double>());
  auto mean = [](const std::vector<double>& v) {
    REQUIRE_FALSE(v.empty());
    double s = 0;
    for (double x : v) s += x;
    return s / static_cast<double>(v.size());
  };
  CHECK(mean(by["storyteller"]["new_episode"]) > mean(by["storyteller"]["summarise"]) + 5);
  CHECK(mean(by["reflector"]["summarise"]) > mean(by["reflector"]["new_episode"]) + 5);
  CHECK(mean(by["elaborator"]["follow_up"]) > mean(by["elaborator"]["summarise"]) + 3);
}

TEST_CASE("vita simulate refuses a used --out, an unknown policy and a bad persona", "[simulation]") {
  TempDir dir;
  const std::string study = shell_quote(kStudy.string());
  SECTION("a non-empty --out") {
    dir.write("used/x.txt", "old");
    const auto r = simulate("--study " + study + " --policy prescripted --out " + shell_quote((dir / "used").string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("is not empty"));
  }
  SECTION("a policy the study does not name") {
    const auto r = simulate("--study " + study + " --policy cleverest --out " + shell_quote((dir / "o").string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("no policy \"cleverest\"") && Contains("adaptive") && Contains("prescripted"));
  }
  SECTION("an unknown persona names the file and the ids it has") {
    const auto r =
        simulate("--study " + study + " --policy prescripted --coachees 1 --weeks 1 --persona nobody --out " +
                 shell_quote((dir / "o").string()));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains("S01 week 1") && Contains("no persona \"nobody\"") && Contains("storyteller"));
  }
  SECTION("a malformed persona names file, line and key") {
    std::ifstream in(kConfigs / "simulation" / "personas.toml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string needle = "[persona.reflector.summarise]\nspeech_s = [20.0, 6.0]";
    const auto at = text.find(needle);
    REQUIRE(at != std::string::npos);
    text.replace(at, needle.size(), "[persona.reflector.summarise]\nspeech_s = 20.0");
    const auto personas = dir.write("personas.toml", text);
    std::size_t line = 1;
    for (std::size_t i = 0; i < at + needle.find("speech_s"); ++i) line += text[i] == '\n';
    const auto r = simulate("--study " + study + " --policy prescripted --coachees 2 --weeks 1 --out " +
                            shell_quote((dir / "o").string()) + " --set " +
                            shell_quote("coachee.personas=\"" + personas.string() + "\""));
    CHECK(r.status == 1);
    CHECK_THAT(r.out, Contains(personas.string() + ":" + std::to_string(line)) &&
                          Contains("persona.reflector.summarise.speech_s") && Contains("expected [mean, sd]"));
  }
}

TEST_CASE("no sentence a simulated coachee can say trips the safety layer", "[simulation][moderation]") {
  // Every sentence of every bank through moderation.local: a flagged answer would end a
  // simulated session as unsafe input and skew the study.
  std::string lines;
  std::size_t count = 0;
  for (const auto& e : fs::directory_iterator(kConfigs / "simulation" / "answers")) {
    std::ifstream in(e.path());
    for (std::string line; std::getline(in, line);) {
      const auto open = line.find('"'), close = line.rfind('"');
      if (open == std::string::npos || close <= open || line.find('=') != std::string::npos) continue;
      lines += line.substr(open + 1, close - open - 1) + "\n";
      ++count;
    }
  }
  REQUIRE(count > 200);
  TempDir dir;
  const auto input = dir.write("sentences.txt", lines);
  const auto r =
      run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " moderate < " + shell_quote(input.string()));
  INFO(r.out.substr(0, 2000));
  std::size_t checked = 0, flagged = 0;
  std::istringstream out(r.out);
  for (std::string line; std::getline(out, line);) {
    if (line.empty() || line[0] != '{') continue;
    const json j = json::parse(line);
    ++checked;
    if (j["flagged"] == true) {
      ++flagged;
      UNSCOPED_INFO("flagged: " << j["text"].get<std::string>());
    }
  }
  CHECK(checked == count);
  CHECK(flagged == 0);
}

namespace {

// Mean reward of week `week` over the coachees whose persona is in `personas`.
double week_mean(const json& summary, int week, const std::set<std::string>& personas) {
  double sum = 0;
  std::size_t n = 0;
  for (const auto& s : summary["sessions"]) {
    if (s["week"] != week || !personas.count(s["persona"].get<std::string>())) continue;
    for (const auto& x : s["rewards"]) sum += x.get<double>(), ++n;
  }
  REQUIRE(n > 0);
  return sum / static_cast<double>(n);
}

}  // namespace

TEST_CASE("the adaptive policy learns what the generic one cannot know", "[simulation][learning]") {
  // The paper's result, in simulation: the study's storytellers and reflectors prefer other
  // actions than the pre-training population, so the frozen generic policy keeps choosing
  // what suits the population, while the adaptive one finds what suits each coachee. Its
  // week 4 must beat its own week 1 and the generic policy's week 4, for every seed.
  const std::set<std::string> differing = {"storyteller", "reflector"};
  TempDir dir;
  for (int seed : {1, 2, 3}) {
    auto run = [&](const std::string& policy) {
      const auto out = dir / (policy + std::to_string(seed));
      const auto r = simulate("--study " + shell_quote(kStudy.string()) + " --policy " + policy +
                              " --coachees 17 --weeks 4 --quiet --seed " + std::to_string(seed) + " --out " +
                              shell_quote(out.string()));
      INFO(r.out);
      REQUIRE(r.status == 0);
      return read_json(out / "summary.json");
    };
    const json generic = run("generic"), adaptive = run("adaptive");
    const double a1 = week_mean(adaptive, 1, differing), a4 = week_mean(adaptive, 4, differing);
    const double g4 = week_mean(generic, 4, differing);
    INFO("seed " << seed << ": adaptive week 1 " << a1 << ", week 4 " << a4 << "; generic week 4 " << g4);
    CHECK(a4 > a1);
    CHECK(a4 > g4);
  }
}

TEST_CASE("every shipped pipeline validates, and the simulated session with every study policy",
          "[simulation][configs]") {
  // A lab starts from these files; a renamed parameter or port must fail here, not in a study.
  const fs::path pipelines = kConfigs / "pipelines";
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(pipelines)) {
    if (e.path().extension() != ".toml") continue;
    ++n;
    const auto r =
        run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " validate " + shell_quote(e.path().string()));
    INFO(e.path() << "\n" << r.out);
    CHECK(r.status == 0);
  }
  CHECK(n >= 6);
  TempDir dir;
  for (const char* policy : {"prescripted", "generic", "adaptive", "random"}) {
    const auto composed =
        dir.write(std::string(policy) + ".toml",
                  "include = [\"" + (kConfigs / "parts" / "simulated-session.toml").string() + "\", \"" +
                      (kConfigs / "policies" /
                       (std::string(policy == std::string("prescripted") ? "scripted" : policy) + ".toml"))
                          .string() +
                      "\"]\n");
    const auto r =
        run_command("env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " validate " + shell_quote(composed.string()));
    INFO(policy << "\n" << r.out);
    CHECK(r.status == 0);
  }
}
