// Every robot file of configs/robots/ is a speaking half and a listening half
// (docs/robots.md): node `robot` from speak/ (speak/<x>.toml or a file it includes there),
// node `coachee` from listen/. So a lab pairs any robot's voice with any way of listening,
// and the swap test runs one coachee through every speak file.
#include <vita/core/pipeline_loader.hpp>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>
#include <vita_test/temp_dir.hpp>

#include <algorithm>
#include <filesystem>
#include <set>

using vita::core::load_pipeline;
using vita::core::NodeSpec;
using vita::test::TempDir;
namespace fs = std::filesystem;

namespace {

const fs::path kRobots = fs::path(VITA_SOURCE_DIR) / "configs" / "robots";

// Robot files not split yet, each with the change that splits it. Remove a name when its
// file is split: the test fails for a name left here after that.
const std::set<std::string> kNotYetSplit = {};

// A robot file or one of its halves, loaded beside the session nodes, whose `session` a
// listen half wires into.
vita::core::LoadResult load_half(const TempDir& dir, const fs::path& half) {
  const fs::path session = fs::path(VITA_SOURCE_DIR) / "configs" / "parts" / "session-nodes.toml";
  return load_pipeline(dir.write("half.toml", "include = [" + nlohmann::json(session.string()).dump() + ", " +
                                                  nlohmann::json(half.string()).dump() + "]\n"));
}

// Whether `file` lies in `dir` or below it (a half may keep its parts in a subfolder).
bool inside(const fs::path& file, const fs::path& dir) {
  const fs::path rel = fs::path(file).lexically_relative(dir);
  return !rel.empty() && *rel.begin() != "..";
}

bool has_input_from(const NodeSpec& n, const std::string& node, const std::string& port) {
  return std::any_of(n.inputs.begin(), n.inputs.end(),
                     [&](const auto& in) { return in.from_node == node && in.from_port == port; });
}

// Whether the session's lines (tree/say) reach node `id`, directly or through the half's own
// nodes (a voice that turns them into audio for a speaker node).
bool fed_by_tree_say(const vita::core::PipelineSpec& spec, const std::string& id) {
  std::set<std::string> seen;
  std::vector<std::string> todo = {id};
  while (!todo.empty()) {
    const NodeSpec* n = spec.find_node(todo.back());
    todo.pop_back();
    if (!n || !seen.insert(n->id).second) continue;
    if (has_input_from(*n, "tree", "say")) return true;
    for (const auto& in : n->inputs) todo.push_back(in.from_node);
  }
  return false;
}

std::vector<fs::path> tomls(const fs::path& dir) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".toml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

TEST_CASE("every robot file is a speak half and a listen half", "[robots][configs]") {
  TempDir dir;
  std::size_t split = 0;
  for (const auto& file : tomls(kRobots)) {
    INFO(file.string());
    const auto r = load_half(dir, file);
    REQUIRE(r.ok());
    const NodeSpec* robot = r.spec.find_node("robot");
    const NodeSpec* coachee = r.spec.find_node("coachee");
    REQUIRE(robot);
    REQUIRE(coachee);
    const bool halves = inside(robot->loc.file, kRobots / "speak") && inside(coachee->loc.file, kRobots / "listen");
    if (kNotYetSplit.count(file.stem().string())) {
      CHECK_FALSE(halves);  // split now: take it off kNotYetSplit
      continue;
    }
    CHECK(inside(robot->loc.file, kRobots / "speak"));
    CHECK(inside(coachee->loc.file, kRobots / "listen"));
    ++split;
  }
  CHECK(split >= 2);
}

TEST_CASE("a speak half defines the robot and a listen half the coachee, and nothing of the other",
          "[robots][configs]") {
  TempDir dir;
  const auto speak = tomls(kRobots / "speak");
  const auto listen = tomls(kRobots / "listen");
  CHECK(speak.size() >= 2);
  CHECK(listen.size() >= 2);
  for (const auto& file : speak) {
    INFO(file.string());
    const auto r = load_half(dir, file);
    REQUIRE(r.ok());
    const NodeSpec* robot = r.spec.find_node("robot");
    REQUIRE(robot);
    CHECK(fed_by_tree_say(r.spec, "robot"));
    CHECK_FALSE(r.spec.find_node("coachee"));
  }
  for (const auto& file : listen) {
    INFO(file.string());
    const auto r = load_half(dir, file);
    REQUIRE(r.ok());
    const NodeSpec* coachee = r.spec.find_node("coachee");
    REQUIRE(coachee);
    CHECK(has_input_from(*coachee, "robot", "spoken"));  // a turn starts when the robot has spoken
    CHECK_FALSE(r.spec.find_node("robot"));
  }
}
