// The committed generic model is what its documented commands make: the commands are read
// from configs/models/README.md and run as written (into a temporary directory), and the
// result must have the committed file's weights and the documented data statistics.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>

using vita::test::read_json;
using vita::test::run_command;
using vita::test::shell_quote;
using vita::test::TempDir;
using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const fs::path kSource = VITA_SOURCE_DIR;

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (auto at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
}

}  // namespace

TEST_CASE("configs/models/generic.json is what the documented commands make", "[simulation][generic-model]") {
  std::ifstream readme(kSource / "configs" / "models" / "README.md");
  REQUIRE(readme);
  std::vector<std::string> commands;
  for (std::string line; std::getline(readme, line);)
    if (line.rfind("build/bin/vita ", 0) == 0) commands.push_back(line);
  REQUIRE(commands.size() == 2);
  CHECK(commands[0].find(" simulate ") != std::string::npos);
  CHECK(commands[1].find(" train-policy ") != std::string::npos);

  // As written, but with the repository's paths made absolute and the outputs in a
  // temporary directory.
  TempDir dir;
  const fs::path data = dir / "pretraining", model = dir / "generic.json";
  for (auto& c : commands) {
    replace_all(c, "build/bin/vita", shell_quote(VITA_EXE));
    replace_all(c, "configs/models/generic.json", shell_quote(model.string()));
    replace_all(c, "simulations/pretraining", shell_quote(data.string()));
    replace_all(c, " configs/", " " + (kSource / "configs").string() + "/");
    const auto r = run_command("cd " + shell_quote(kSource.string()) + " && env VITA_PLUGIN_PATH= " + c);
    INFO(c << "\n" << r.out);
    REQUIRE(r.status == 0);
  }

  // The data: 748 rewards whose mean and sd match the paper's dataset (-2.72, 5.59).
  const json summary = read_json(data / "summary.json");
  std::vector<double> rewards;
  for (const auto& s : summary["sessions"])
    for (const auto& x : s["rewards"]) rewards.push_back(x.get<double>());
  REQUIRE(rewards.size() == 748);
  double mean = 0, ss = 0;
  for (double x : rewards) mean += x;
  mean /= static_cast<double>(rewards.size());
  for (double x : rewards) ss += (x - mean) * (x - mean);
  const double sd = std::sqrt(ss / static_cast<double>(rewards.size() - 1));
  INFO("mean " << mean << ", sd " << sd);
  CHECK(std::abs(mean - -2.72) < 0.1);
  CHECK(std::abs(sd - 5.59) < 0.1);

  // The model: the committed file's network, weight for weight. (Training is deterministic
  // for a build; a compiler or flags that round differently would show here first.)
  const json made = read_json(model), committed = read_json(kSource / "configs" / "models" / "generic.json");
  CHECK(made["metadata"]["transitions"] == 748);
  CHECK(made["layers"] == committed["layers"]);
  REQUIRE(made["weights"].size() == committed["weights"].size());
  double worst = 0;
  for (std::size_t l = 0; l < made["weights"].size(); ++l) {
    for (const char* part : {"W", "b"}) {
      const json a = made["weights"][l][part].flatten(), b = committed["weights"][l][part].flatten();
      REQUIRE(a.size() == b.size());
      for (auto it = a.begin(); it != a.end(); ++it)
        worst = std::max(worst, std::abs(it->get<double>() - b[it.key()].get<double>()));
    }
  }
  INFO("largest weight difference " << worst);
  CHECK(worst < 1e-9);
  // The box of states the data covered, which policy.dqn clips its inputs to.
  REQUIRE(committed.contains("input_ranges"));
  CHECK(made["input_ranges"] == committed["input_ranges"]);
}
