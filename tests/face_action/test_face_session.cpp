// A whole coaching session seen by a "camera": the real `vita` binary runs the shipped session
// parts (session node, language, safety, tree, scripted policy, console robot) with
// sensor.image_sequence playing face crops of face-api's demo photos -> detector.face_expression
// -> the session's valence input. The first seconds show unsmiling faces (the baseline), then
// smiling ones. The record must hold the baseline, each turn's mean valence, and rewards whose
// FV term is scaled by that baseline; smiling turns must be positive.
#include "../face/face_test_support.hpp"

#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <thread>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The complete lines of a JSON-lines file that another process is still writing.
std::vector<json> complete_lines(const fs::path& file) {
  std::ifstream in(file);
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<json> lines;
  std::size_t start = 0;
  for (auto end = text.find('\n'); end != std::string::npos; start = end + 1, end = text.find('\n', start))
    if (end > start) lines.push_back(json::parse(text.substr(start, end - start)));
  return lines;
}

// Waits (up to a minute, polling; a bound for a stuck run, not a timing goal) until `ready`.
template <typename F>
bool wait_until(F ready) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    if (ready()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return ready();
}

// The PNG crops with `look`, as `count` files cycling through them, named from `first`.
std::vector<std::string> write_crops(const fs::path& folder, const std::string& look, int count, int first) {
  std::vector<cv::Mat> crops;
  for (const auto& c : face_test::sample_crops())
    if (c.look == look) {
      cv::Mat bgr;
      cv::cvtColor(face_test::crop_mat(c), bgr, cv::COLOR_RGB2BGR);
      crops.push_back(bgr);
    }
  REQUIRE(!crops.empty());
  std::vector<std::string> names;
  for (int i = 0; i < count; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%04d.png", first + i);
    // Same images under several names: write once per distinct crop, hard-link the rest.
    const auto file = folder / name;
    const auto& img = crops[static_cast<std::size_t>(i) % crops.size()];
    if (i < static_cast<int>(crops.size())) REQUIRE(cv::imwrite(file.string(), img));
    else fs::create_hard_link(folder / names[static_cast<std::size_t>(i) % crops.size()], file);
    names.push_back(name);
  }
  return names;
}

double fv_of(double v, double lo, double hi) { return std::clamp(20.0 * (v - lo) / (hi - lo) - 10.0, -10.0, 10.0); }

}  // namespace

TEST_CASE("a session on an image sequence: baseline and per-turn valence reach the record and the reward",
          "[face_action][session][runtime]") {
  vita::test::TempDir dir;
  // 5 s of unsmiling faces at 10 fps (the 1 s baseline lies inside them even when the session
  // begins seconds after the camera starts on a busy machine), then 40 s of smiles.
  const auto folder = dir.path() / "frames";
  fs::create_directories(folder);
  auto files = write_crops(folder, "downcast", 50, 0);
  const auto smiles = write_crops(folder, "smiling", 400, 50);
  files.insert(files.end(), smiles.begin(), smiles.end());
  json file_list = files;

  dir.write("study.toml", R"([study]
name = "vision test"
weeks = ["savouring", "gratitude", "accomplishment", "optimism"]
turns = 4
baseline_s = 1.0
)");
  const fs::path configs = fs::path(VITA_SOURCE_DIR) / "configs";
  const auto pipeline = dir.write("session.toml", "include = [\"" + (configs / "parts/session-nodes.toml").string() +
                                                      "\", \"" + (configs / "parts/session-tree.toml").string() +
                                                      "\", \"" + (configs / "language/template.toml").string() +
                                                      "\", \"" + (configs / "safety/local.toml").string() + "\", \"" +
                                                      (configs / "policies/scripted.toml").string() + "\", \"" +
                                                      (configs / "robots/console.toml").string() + "\"]\n" +
                                                      R"(
[pipeline]
name = "vision-session-test"
log_level = "warn"

[[node]]
id = "camera"
plugin = "sensor.image_sequence"
params = { folder = ")" + folder.string() + R"(", fps = 10, files = )" +
                                                      file_list.dump() + R"( }

[[node]]
id = "expression"
plugin = "detector.face_expression"
params = { face_source = "whole_frame", smoothing_s = 0.3 }
inputs = { frames = "camera/frames" }

[[node]]
id = "affect_log"
plugin = "utility.recorder"
params = { file = "affect.jsonl" }
inputs = { in = { from = "expression/affect", queue = 4096 } }

[[node]]
id = "baseline_log"
plugin = "utility.recorder"
params = { file = "baseline.jsonl" }
inputs = { in = "session/baseline" }

[wire.session]
valence = { from = "expression/affect", queue = 4096 }
)");

  const std::string command =
      "cd " + vita::test::shell_quote(dir.path().string()) +
      " && env VITA_PLUGIN_PATH= " + vita::test::shell_quote(VITA_EXE) + " run " +
      vita::test::shell_quote(pipeline.string()) + " --coachee V01 --week 1 --set " +
      vita::test::shell_quote("session.study=\"" + (dir.path() / "study.toml").string() + "\"") + " > out.txt 2>&1";
  FILE* stdin_pipe = ::popen(command.c_str(), "w");
  REQUIRE(stdin_pipe);
  auto answer = [&](const std::string& line) {
    std::fputs((line + "\n").c_str(), stdin_pipe);
    std::fflush(stdin_pipe);
  };

  const fs::path records = dir.path() / "records" / "V01";
  fs::path session;
  auto session_meta = [&]() -> json {
    if (session.empty()) {
      std::error_code ec;
      if (!fs::is_directory(records, ec)) return json();
      for (const auto& e : fs::directory_iterator(records)) session = e.path();
      if (session.empty()) return json();
    }
    try {
      return vita::test::read_json(session / "session.json");
    } catch (const std::exception&) {
      return json();  // not written yet
    }
  };
  auto latest_valence = [&] {
    const auto lines = complete_lines(dir.path() / "affect.jsonl");
    return lines.empty() ? std::make_pair(std::size_t{0}, 0.0)
                         : std::make_pair(lines.size(), lines.back()["body"]["values"]["valence"].get<double>());
  };
  auto turns_recorded = [&] { return session.empty() ? 0 : complete_lines(session / "turns.jsonl").size(); };

  // The baseline is announced once its second is over; then the answers wait for the smiles,
  // so that every turn after the first sees smiling faces only.
  const bool baseline_written = wait_until([&] {
    session_meta();  // finds the record directory
    return !complete_lines(dir.path() / "baseline.jsonl").empty();
  });
  bool smiling = baseline_written && wait_until([&] { return latest_valence().second > 0.3; });
  for (std::size_t turn = 0; smiling && turn < 4; ++turn) {
    // A few more frames for this turn, after the previous turn was recorded.
    smiling = wait_until([&] { return turns_recorded() >= turn; });
    const auto seen = latest_valence().first;
    smiling = smiling && wait_until([&] { return latest_valence().first >= seen + 3; });
    answer("Today I remembered a lovely afternoon with friends, number " + std::to_string(turn) + ".");
  }
  const int status = ::pclose(stdin_pipe);
  std::ifstream out_file(dir.path() / "out.txt");
  const std::string out((std::istreambuf_iterator<char>(out_file)), std::istreambuf_iterator<char>());
  INFO(out);
  REQUIRE(baseline_written);
  REQUIRE(smiling);
  REQUIRE(WIFEXITED(status));
  REQUIRE(WEXITSTATUS(status) == 0);

  const json meta = session_meta();
  CHECK(meta["end_reason"] == "completed");
  const json& baseline = meta["valence_baseline"];
  INFO(meta.dump(2));
  CHECK(baseline["ready"] == true);
  CHECK(baseline["span_s"] == 1.0);
  CHECK(baseline["samples"].get<int>() >= 3);
  const double vmin = baseline["min"], vmax = baseline["max"];
  CHECK(vmin <= vmax);
  CHECK(vmax < 0.0);  // unsmiling faces only
  REQUIRE(baseline["used"] == (vmax > vmin));

  // The same baseline was published on session/baseline, once.
  const auto published = vita::test::read_json_lines(dir.path() / "baseline.jsonl");
  REQUIRE(published.size() == 1);
  CHECK(published[0]["body"]["label"] == "valence_baseline");
  CHECK(published[0]["body"]["data"]["min"] == vmin);
  CHECK(published[0]["body"]["data"]["max"] == vmax);
  CHECK(published[0]["body"]["data"]["coachee"] == "V01");

  const auto turns = vita::test::turns_of(session);
  REQUIRE(turns.size() == 4);
  for (std::size_t i = 0; i < turns.size(); ++i) {
    const json& t = turns[i];
    INFO("turn " << i << ": " << t.dump());
    REQUIRE(t["valence"].is_number());
    CHECK(t["valence_samples"].get<int>() >= 3);
    const double v = t["valence"];
    const json& terms = t["reward_terms"];
    CHECK(terms["fv_from_valence"] == true);
    CHECK(terms["range"] == (baseline["used"] ? "baseline" : "default"));
    const double lo = terms["vmin"], hi = terms["vmax"];
    if (baseline["used"]) {
      CHECK(lo == vmin);
      CHECK(hi == vmax);
    }
    CHECK(terms["fv"].get<double>() == Approx(fv_of(v, lo, hi)).margin(1e-9));
    if (i == 0) {
      CHECK(t["reward"].is_null());  // no action before the first answer
    } else {
      CHECK(t["reward"].get<double>() == Approx(terms["sd"].get<double>() + terms["fv"].get<double>()).margin(1e-9));
      // Smiling faces only: positive valence, above the unsmiling baseline, FV at its top.
      CHECK(v > 0.3);
      CHECK(terms["fv"].get<double>() == Approx(10.0));
    }
  }
}
