// A whole session through the web face's speaking half (configs/robots/speak/webface.toml),
// with `vita run`, a typed coachee fed from a pipe and a browser watching the face: the page
// shows every line the robot says, in order, up to the closing line.
#include <vita/vita.hpp>

#include <catch2/catch.hpp>
#include <vita_test/browser.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <filesystem>
#include <fstream>
#include <set>
#include <thread>

#include <signal.h>
#include <sys/wait.h>

using nlohmann::json;
namespace fs = std::filesystem;
using vita::test::shell_quote;

namespace {

std::string read_file(const fs::path& p) {
  std::ifstream in(p);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Waits for the child, at most `limit`; kills it if it takes longer. Returns its exit code.
int wait_exit(pid_t pid, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  int status = 0;
  while (::waitpid(pid, &status, WNOHANG) == 0) {
    if (std::chrono::steady_clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

}  // namespace

TEST_CASE("web_face: a whole session through speak/webface.toml runs to its closing line with a browser attached",
          "[web_face][session]") {
  vita::test::TempDir dir;
  const std::string src = VITA_SOURCE_DIR;
  const auto pipeline =
      dir.write("pipeline.toml",
                "include = [\"" + src + "/configs/parts/session-nodes.toml\", \"" + src +
                    "/configs/parts/session-tree.toml\", \"" + src + "/configs/policies/scripted.toml\", \"" + src +
                    "/configs/robots/speak/webface.toml\", \"" + src + "/configs/language/template.toml\", \"" + src +
                    "/configs/safety/local.toml\"]\n"
                    "[pipeline]\nname = \"webface-session\"\nlog_level = \"warn\"\n"
                    "[[node]]\nid = \"coachee\"\nplugin = \"sensor.console\"\n"
                    "params = { stop_at_eof = false }\n"
                    "inputs = { spoken = \"robot/spoken\" }\n");
  const fs::path records = dir / "records", url_file = dir / "url.txt", log = dir / "vita.log";
  // No sound card here: the speaker writes each line's WAV file, as fast as it comes.
  const std::string command =
      "exec env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string()) +
      " --coachee W01 --week 1 --records " + shell_quote(records.string()) + " --set face.port=0 --set " +
      shell_quote("face.url_file=\"" + url_file.string() + "\"") +
      " --set face.caption='\"always\"' --set face.idle_motion=false --set robot.device='\"\"' > " +
      shell_quote(log.string()) + " 2>&1";
  auto child = vita::test::spawn_with_input_pipe({"/bin/sh", "-c", command});

  // The coachee answers only once the browser shows the face.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!fs::exists(url_file)) {
    INFO(read_file(log));
    REQUIRE(std::chrono::steady_clock::now() < deadline);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::string url = read_file(url_file);
  url.erase(url.find_last_not_of("\n") + 1);
  vita::test::Browser browser(VITA_SOURCE_DIR "/tests/web_face");
  const int page = browser.open(url);
  browser.wait(page, "window.vitaFace && window.vitaFace.snapshot().connected");
  const std::string answers = vita::test::kEightAnswers;
  REQUIRE(::write(child.input, answers.data(), answers.size()) == static_cast<ssize_t>(answers.size()));
  ::close(child.input);

  // The closing line reaches the page before vita run ends (the speaker says it, then the
  // tree closes the session).
  const auto last = browser.wait(
      page,
      "(() => { const h = window.vitaFace.snapshot().history; return h.length && h[h.length - 1].kind === 'closing' "
      "? h : null; })()",
      240000);
  const int status = wait_exit(child.pid, std::chrono::seconds(120));
  INFO(read_file(log));
  REQUIRE(status == 0);

  std::vector<fs::path> sessions;
  for (const auto& e : fs::directory_iterator(records / "W01")) sessions.push_back(e.path());
  REQUIRE(sessions.size() == 1);
  CHECK(vita::test::read_json(sessions[0] / "session.json")["end_reason"] == "completed");

  // The page connected after the first lines (chromium takes seconds to start) and showed the
  // line then being said; from there on it showed every line the speaker played (one WAV
  // each), in order, with no gap, and the session's decided lines among them.
  std::size_t played = 0;
  for (const auto& e : fs::directory_iterator(records / "voice" / "robot"))
    if (e.path().extension() == ".wav") ++played;
  REQUIRE(!last.empty());
  for (std::size_t i = 1; i < last.size(); ++i) CHECK(last[i].at("n") == last[i - 1].at("n").get<int>() + 1);
  CHECK(last.back().at("n") == played);
  std::vector<std::string> shown;
  for (const auto& l : last) shown.push_back(l.at("text").get<std::string>());
  std::size_t at = 0;
  const auto turns = vita::test::turns_of(sessions[0]);
  REQUIRE(turns.size() == 8);
  std::size_t decided = 0;
  for (const auto& t : turns) {
    if (!t.contains("line") || !t["line"].is_object()) continue;  // the last answer closes the session
    ++decided;
    const auto text = t["line"].value("text", std::string());
    const auto it = std::find(shown.begin() + static_cast<std::ptrdiff_t>(at), shown.end(), text);
    INFO("turn " << t.value("turn", -1) << ": " << text);
    REQUIRE(it != shown.end());
    at = static_cast<std::size_t>(it - shown.begin()) + 1;
  }
  CHECK(decided == 7);
  // The session's emotion words, each on its face.
  const std::map<std::string, std::string> faces = {
      {"happy", "happy"}, {"calm", "neutral"}, {"curious", "listening"}, {"sad", "sad"}, {"serious", "thinking"}};
  std::set<std::string> words;
  for (const auto& l : last) {
    const auto from = l.at("from").get<std::string>();
    INFO(l.dump());
    REQUIRE(faces.count(from) == 1);
    CHECK(l.at("emotion") == faces.at(from));
    words.insert(from);
  }
  CHECK(words.size() >= 2);  // a session says more than one kind of line
}
