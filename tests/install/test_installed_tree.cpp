// An install works on its own: `cmake --install` to a prefix, then the source tree and the
// build tree out of reach (empty tmpfs mounted over both in a private mount namespace, so any
// path into them fails), and `vita face`, `vita run` of an installed pipeline, `vita run` of a
// lab's pipeline that includes installed configs, and `vita moderate` still work.
// Needs root for the mounts: tests/CMakeLists.txt runs it as a ctest entry that is skipped
// (exit 77) elsewhere; the tag keeps it out of the ordinary run. One install, then each
// command in turn (not SECTIONs, which would install once per command).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace {

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;
using vita::test::run_command;
using vita::test::shell_quote;

const fs::path kSource = VITA_SOURCE_DIR;
const fs::path kBuild = VITA_BINARY_DIR;

// Runs `command` with the source and build trees hidden. The build tree is covered first: it
// may lie inside the source tree, which then hides it from a second mount.
vita::test::CommandResult out_of_reach(const std::string& command) {
  std::string hide;
  for (const fs::path& tree : {kBuild, kSource})
    hide += "mount -t tmpfs vita-hidden " + shell_quote(tree.string()) + " && ";
  const std::string check = "! test -e " + shell_quote((kSource / "CMakeLists.txt").string()) + " && ! test -e " +
                            shell_quote((kBuild / "CMakeCache.txt").string()) + " && ";
  return run_command(
      "unshare --mount --propagation private sh -c " +
      shell_quote(hide + check + "env -u VITA_PLUGIN_PATH -u VITA_CONFIG_PATH sh -c " + shell_quote(command)));
}

}  // namespace

TEST_CASE("an installed VITA runs with the source and build trees out of reach", "[.installed]") {
  vita::test::TempDir tmp;
  const fs::path prefix = tmp / "prefix";
  {
    const auto r =
        run_command("cmake --install " + shell_quote(kBuild.string()) + " --prefix " + shell_quote(prefix.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
  }
  // The data and the configs are under share/vita, nothing beside the plugins.
  const fs::path share = prefix / "share" / "vita";
  CHECK(fs::is_regular_file(share / "detector.face_expression" / "face_expression_model.bin"));
  CHECK(fs::is_regular_file(share / "detector.face" / "tiny_face_detector_model.bin"));
  CHECK(fs::is_regular_file(share / "language.template" / "afinn-165.json"));
  CHECK(fs::is_regular_file(share / "configs" / "pipelines" / "console.toml"));
  CHECK(fs::is_regular_file(share / "configs" / "exercises" / "gratitude.toml"));
  CHECK(fs::is_regular_file(share / "configs" / "models" / "generic.json"));
  for (const auto& entry : fs::directory_iterator(prefix / "lib" / "vita" / "plugins"))
    CHECK_FALSE(entry.is_directory());

  const std::string vita = shell_quote((prefix / "bin" / "vita").string());
  const std::string run_dir = shell_quote(tmp.path().string());
  // Inputs copied out of the trees before they are hidden.
  fs::copy_file(kSource / "plugins" / "detector" / "face_expression" / "node_modules" / "@vladmandic" / "face-api" /
                    "demo" / "sample2.jpg",
                tmp / "photo.jpg");
  const fs::path answers = tmp.write("answers.txt", vita::test::kEightAnswers);

  {  // the trees really are out of reach
    const auto r = out_of_reach("ls " + shell_quote(kSource.string()));
    INFO(r.out);
    CHECK(r.status == 0);
    CHECK(r.out.empty());
  }

  {  // vita face finds faces with their expressions
    const auto r = out_of_reach(vita + " face --json " + shell_quote((tmp / "photo.jpg").string()) + " 2>/dev/null");
    INFO(r.out);
    REQUIRE(r.status == 0);
    const json line = json::parse(r.out.substr(0, r.out.find('\n')));
    REQUIRE_FALSE(line.at("faces").empty());
    double sum = 0;
    for (const auto& [name, p] : line.at("faces").at(0).at("expressions").items()) sum += p.get<double>();
    CHECK(sum == Approx(1.0).epsilon(0.01));
  }

  {  // vita run of an installed pipeline runs a whole session
    const auto r = out_of_reach("cd " + run_dir + " && " + vita + " run " +
                                shell_quote((share / "configs" / "pipelines" / "console.toml").string()) +
                                " --coachee I01 --week 1 < " + shell_quote(answers.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
    CHECK_THAT(r.out, Contains("coach: Hello"));
    REQUIRE(fs::is_directory(tmp / "records" / "I01"));
    CHECK(fs::exists(tmp / "models" / "I01.json"));
  }

  {  // vita run of a lab's pipeline that includes installed configs
    tmp.write("lab/study.toml",
              "include = [\"vita:pipelines/console.toml\"]\n"
              "[pipeline]\nname = \"lab-study\"\nrecords = \"lab-records\"\n");
    const auto r = out_of_reach("cd " + run_dir + " && " + vita + " run lab/study.toml --coachee L01 --week 1 < " +
                                shell_quote(answers.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
    CHECK_THAT(r.out, Contains("coach: Hello"));
    CHECK(fs::is_directory(tmp / "lab" / "lab-records" / "L01"));
  }

  {  // vita moderate screens lines with the installed moderation.local
    const auto r = out_of_reach("printf 'I am going to punch my colleague\\nI had a lovely walk\\n' | " + vita +
                                " moderate 2>/dev/null");
    INFO(r.out);
    REQUIRE(r.status == 0);
    std::istringstream lines(r.out);
    std::string first, second;
    std::getline(lines, first);
    std::getline(lines, second);
    CHECK(json::parse(first).at("flagged") == true);
    CHECK(json::parse(second).at("flagged") == false);
  }
}
