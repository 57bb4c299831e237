// `vita NAME` for a command of its own executable, vita-NAME (docs/architecture.md: Commands):
// found beside vita first, then on PATH, run with vita's arguments and its exit code passed
// on; listed by `vita help`; an unknown one named with where it was looked for.
#include "vita_cmd.hpp"

#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <filesystem>

namespace fs = std::filesystem;
using Catch::Contains;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;

namespace {

// An executable shell script `dir/file` that prints `tag` and each argument in brackets,
// then exits with `code`.
fs::path write_tool(const TempDir& dir, const std::string& file, const std::string& tag, int code) {
  const auto path = dir.write(file, "#!/bin/sh\necho \"" + tag + "\"\nfor a in \"$@\"; do echo \"[$a]\"; done\nexit " +
                                        std::to_string(code) + "\n");
  fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec, fs::perm_options::add);
  return path;
}

// `vita ARGS` (the build's) with `dir` first on PATH.
vita::test::CommandResult vita_with_path(const fs::path& exe, const fs::path& dir, const std::string& args) {
  return run_command("env VITA_PLUGIN_PATH= PATH=" + shell_quote(dir.string()) + ":\"$PATH\" " +
                     shell_quote(exe.string()) + " " + args);
}

}  // namespace

TEST_CASE("vita nosuchcmd: exit 2, and the message names where vita-nosuchcmd was looked for", "[cli][tools]") {
  TempDir dir;
  const auto r = vita_with_path(VITA_EXE, dir.path(), "nosuchcmd --json");
  CHECK(r.status == 2);
  CHECK_THAT(r.out, Contains("unknown command 'nosuchcmd'") && Contains("no vita-nosuchcmd") &&
                        Contains("beside vita (" + fs::path(VITA_EXE).parent_path().string() + ")") &&
                        Contains("on PATH (" + dir.path().string() + ":"));
  // A name that is a path is no command, whatever lies there.
  write_tool(dir, "vita-sub/x", "not me", 0);
  const auto sub = vita_with_path(VITA_EXE, dir.path(), "sub/x");
  CHECK(sub.status == 2);
  CHECK_THAT(sub.out, Contains("unknown command 'sub/x'"));
  CHECK_THAT(sub.out, !Contains("not me"));
}

TEST_CASE("vita X runs a third-party vita-X on PATH with its arguments and exit code", "[cli][tools]") {
  TempDir dir;
  write_tool(dir, "vita-hello", "hello tool", 7);
  const auto r = vita_with_path(VITA_EXE, dir.path(), "hello one 'two words' --json");
  CHECK(r.status == 7);
  CHECK(r.out == "hello tool\n[one]\n[two words]\n[--json]\n");
  // A file that is not executable is not a command.
  dir.write("vita-plain", "#!/bin/sh\necho plain\n");
  CHECK(vita_with_path(VITA_EXE, dir.path(), "plain").status == 2);
}

TEST_CASE("vita X prefers the vita-X beside vita over one on PATH", "[cli][tools]") {
  TempDir dir;
  const fs::path bin = dir.path() / "bin";
  fs::create_directories(bin);
  fs::copy_file(VITA_EXE, bin / "vita");
  write_tool(dir, "bin/vita-twin", "beside", 0);
  write_tool(dir, "path/vita-twin", "on path", 0);
  const auto r = vita_with_path(bin / "vita", dir.path() / "path", "twin");
  CHECK(r.status == 0);
  CHECK(r.out == "beside\n");
  const auto help = vita_with_path(bin / "vita", dir.path() / "path", "help");
  CHECK_THAT(help.out, Contains("vita twin  " + (bin / "vita-twin").string()));
  CHECK_THAT(help.out, !Contains((dir.path() / "path" / "vita-twin").string()));
}

TEST_CASE("vita help lists the tools beside vita and on PATH", "[cli][tools]") {
  TempDir dir;
  write_tool(dir, "vita-hello", "hello tool", 0);
  const auto r = vita_with_path(VITA_EXE, dir.path(), "help");
  CHECK(r.status == 0);
  CHECK_THAT(r.out,
             Contains("vita run FILE") && Contains("vita hello") && Contains((dir.path() / "vita-hello").string()));
  // Every vita-<command> this build made: the coaching commands of tools/ when they are built.
  int listed = 0;
  for (const auto& entry : fs::directory_iterator(fs::path(VITA_EXE).parent_path())) {
    const std::string file = entry.path().filename().string();
    if (file.rfind("vita-", 0) != 0) continue;
    INFO(file);
    CHECK_THAT(r.out, Contains("vita " + file.substr(5) + " ") && Contains(entry.path().string()));
    ++listed;
  }
#ifdef VITA_TOOLS_BUILT
  CHECK(listed >= 7);
#endif
}

#ifdef VITA_TOOLS_BUILT
TEST_CASE("vita face loads its plugins at run time: without a plugin folder it names the missing plugin",
          "[cli][tools]") {
  // vita and vita-face alone in a bin/ with no lib/vita/plugins beside it: the chain is the
  // plugins of a pipeline, not code linked into the tool.
  TempDir dir;
  const fs::path bin = dir.path() / "bin";
  fs::create_directories(bin);
  const fs::path built = fs::path(VITA_EXE).parent_path();
  fs::copy_file(VITA_EXE, bin / "vita");
  fs::copy_file(built / "vita-face", bin / "vita-face");
  const auto photo = dir.write("photo.jpg", "any bytes: no plugin gets to read them\n");
  const auto r = run_command("env VITA_PLUGIN_PATH= " + shell_quote((bin / "vita").string()) + " face " +
                             shell_quote(photo.string()));
  CHECK(r.status == 1);
  CHECK_THAT(r.out, Contains("unknown plugin 'sensor.image_sequence'") && Contains("unknown plugin 'detector.face'"));
}
#endif
