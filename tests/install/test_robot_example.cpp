// docs/robots.md's worked example as a lab does it: install VITA, copy examples/robot_actuator
// into a folder of the lab's, build its robot actuator there against the installed SDK only,
// and run the shipped session with that robot, swapped in by the one include of robot.toml,
// against its fake robot, to the closing line.
#include "install_helpers.hpp"

#include <catch2/catch.hpp>
#include <vita_test/peer.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;
using vita::test::run_command;
using vita::test::shell_quote;

TEST_CASE("a robot actuator built out of tree against the installed SDK says a whole session", "[install][robots]") {
  vita::test::TempDir tmp;
  const fs::path prefix = tmp / "prefix";
  vita::test::install::install_to(prefix);

  const fs::path lab = tmp / "lab";
  fs::create_directories(lab);
  for (const char* file :
       {"CMakeLists.txt", "line_robot.cpp", "speak.toml", "robot.toml", "session.toml", "fake_robot.py"})
    fs::copy_file(fs::path(VITA_SOURCE_DIR) / "examples" / "robot_actuator" / file, lab / file);
  vita::test::install::configure_and_build(lab, lab / "build", prefix);
  REQUIRE(fs::exists(lab / "build" / "vita-example.line_robot.so"));

  const std::string vita =
      "env -u VITA_CONFIG_PATH VITA_PLUGIN_PATH= " + shell_quote((prefix / "bin" / "vita").string());
  {
    const auto r = run_command(vita + " plugins example.line_robot --path " + shell_quote((lab / "build").string()));
    INFO(r.out);
    CHECK(r.status == 0);
    CHECK_THAT(r.out, Contains("example.line_robot") && Contains("emotions"));
  }

  fs::create_directories(tmp / "peer");
  vita::test::Peer robot({"python3", (lab / "fake_robot.py").string(), "--ms-per-word", "1"}, tmp / "peer");
  const fs::path answers = tmp.write("answers.txt", vita::test::kEightAnswers);
  const auto r = run_command("cd " + shell_quote(lab.string()) + " && timeout 120 " + vita + " run session.toml" +
                             " --set robot.port=" + robot.address() + " --coachee P01 --week 1 --records " +
                             shell_quote((tmp / "records").string()) + " < " + shell_quote(answers.string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  CHECK_THAT(r.out, Contains("(completed)"));
  robot.kill();

  const auto calls = robot.calls();
  REQUIRE(calls.size() == 12);  // greeting, introduction, explanation, first question, 7 decided lines, closing
  CHECK(calls.front().at("emotion") == "smile");  // speak.toml's name for happy
  const json closing = calls.back();
  CHECK_THAT(closing.at("say").get<std::string>(), Contains("see you next week"));
  CHECK(closing.at("gesture") == "wave");  // speak.toml's name for bye
  REQUIRE(fs::is_directory(tmp / "records" / "P01"));
  for (const auto& record : fs::directory_iterator(tmp / "records" / "P01"))
    CHECK(vita::test::read_json(record.path() / "session.json").at("end_reason") == "completed");
}
