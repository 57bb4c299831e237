// SIGINT to a running `vita simulate --jobs 2`: the sessions running stop cleanly (their
// records closed, naming the signal), no more start, and the summary is written.
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

using vita::test::read_json;
using vita::test::TempDir;
using nlohmann::json;
namespace fs = std::filesystem;

TEST_CASE("SIGINT stops vita simulate --jobs 2 cleanly, with every record closed and the summary written",
          "[simulation][signals]") {
  TempDir dir;
  const fs::path out = dir.path() / "out", log = dir.path() / "log.txt";
  const std::string study = (fs::path(VITA_SOURCE_DIR) / "configs" / "studies" / "default.toml").string();
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::unsetenv("VITA_PLUGIN_PATH");
    ::execl(VITA_EXE, VITA_EXE, "simulate", "--study", study.c_str(), "--policy", "random", "--coachees", "40",
            "--jobs", "2", "--quiet", "--out", out.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Once a session has begun (its record exists), interrupt.
  bool begun = false;
  for (int i = 0; i < 1500 && !begun; ++i) {
    std::error_code ec;
    for (auto it = fs::recursive_directory_iterator(out / "records", ec);
         !ec && it != fs::recursive_directory_iterator(); it.increment(ec))
      begun = begun || it->path().filename() == "session.json";
    if (!begun) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  REQUIRE(begun);
  ::kill(child, SIGINT);
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  std::ifstream in(log);
  const std::string output((std::istreambuf_iterator<char>(in)), {});
  INFO(output);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 128 + SIGINT);
  CHECK_THAT(output, Catch::Contains("stopped by SIGINT"));
  const json summary = read_json(out / "summary.json");
  // Not all 40: the rest never started.
  CHECK(summary["sessions"].size() < 40);
  std::size_t records = 0;
  for (const auto& e : fs::recursive_directory_iterator(out / "records"))
    if (e.path().filename() == "session.json") {
      ++records;
      const json meta = read_json(e.path());
      INFO(e.path());
      CHECK(meta.contains("end_reason"));
    }
  CHECK(records >= 1);
}
