// The SDK as a third party gets it: install VITA, build examples/third_party_plugin against
// the installed CMake package only, load the result, and run it in a pipeline with the
// installed `vita`.
#include "../plugin/test_helpers.hpp"
#include "install_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>

#include <sys/wait.h>
#include <cstdio>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

const fs::path kSource = VITA_SOURCE_DIR;

using Run = vita::test::CommandResult;
using vita::test::run_command;
using vita::test::shell_quote;

std::vector<json> read_jsonl(const fs::path& file) {
  std::vector<json> out;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(json::parse(line));
  return out;
}

vita::Params defaults_with(const vita::Contract& c, const json& overrides) {
  json values = json::object();
  for (const auto& p : c.params) values[p.name] = p.default_value;
  for (const auto& [k, v] : overrides.items()) values[k] = v;
  return vita::Params(values);
}

}  // namespace

TEST_CASE("an out-of-tree plugin builds against the installed SDK, loads and runs", "[install]") {
  vita::test::TempDir tmp;
  const fs::path prefix = tmp / "prefix";
  const fs::path build = tmp / "build";

  // 1. Install the main project as a package manager would.
  vita::test::install::install_to(prefix);
  CHECK(fs::exists(prefix / "bin" / "vita"));
  CHECK(fs::exists(prefix / "include" / "vita" / "vita.hpp"));
  CHECK(fs::exists(prefix / "include" / "vita" / "testing.hpp"));
  CHECK(fs::exists(prefix / "include" / "vita" / "version.hpp"));  // generated from project(VERSION)
  CHECK(fs::exists(prefix / "lib" / "cmake" / "vita" / "vitaConfig.cmake"));
  CHECK(fs::exists(prefix / "lib" / "cmake" / "vita" / "VitaPlugin.cmake"));
  CHECK(fs::exists(prefix / "lib" / "vita" / "plugins" / "vita-utility.recorder.so"));
  // Test fixtures are never installed.
  CHECK_FALSE(fs::exists(prefix / "lib" / "vita" / "plugins" / "vita-test.leaves.so"));

  CHECK(fs::exists(prefix / "include" / "vita_toml_read" / "read.hpp"));
  CHECK(fs::exists(prefix / "lib" / "libvita_toml_read.a"));

  // 2. Configure and build the example with nothing but the installed prefix.
  auto configure_and_build = [&](const fs::path& source, const fs::path& into) {
    vita::test::install::configure_and_build(source, into, prefix);
  };
  configure_and_build(kSource / "examples" / "third_party_plugin", build);
  const fs::path so = build / "vita-example.word_counter.so";
  REQUIRE(fs::exists(so));
  // Its own unit test, built with the installed test kit (vita::testing) only, passes.
  {
    const Run t = run_command(shell_quote((build / "word_counter_test").string()));
    INFO(t.out);
    CHECK(t.status == 0);
    CHECK_THAT(t.out, Contains("All tests passed (") && Contains("2 test cases"));
  }

  // 3. Load it through the registry like the host does, and drive the node directly.
  {
    vita::test::ScopedEnv env("VITA_PLUGIN_PATH", std::nullopt);
    vita::core::PluginRegistry registry({build});
    auto lib = registry.load("example.word_counter");
    CHECK(lib->path() == fs::canonical(so));
    const vita::Contract& c = lib->contract();
    CHECK(c.name == "example.word_counter");
    CHECK(c.kind == vita::Kind::detector);
    REQUIRE(c.find_input("text") != nullptr);
    CHECK(c.find_input("text")->type == "text");
    REQUIRE(c.find_output("counts") != nullptr);
    CHECK(c.find_output("counts")->type == "record");
    REQUIRE(c.find_output("mentions") != nullptr);
    CHECK(c.find_output("mentions")->type == "event");
    for (const char* p : {"watch", "stop_words", "min_length", "top_n", "ignore_case"})
      CHECK(c.find_param(p) != nullptr);

    auto node = lib->create_node();
    node->configure(defaults_with(c, {{"watch", {"tired"}}, {"top_n", 2}}));
    vita::testing::RecordingContext ctx;
    node->start(ctx);
    vita::msg::Text t;
    t.text = "Tired, so tired. The day was long";
    const auto m = t.to_message();
    node->on_message(ctx, vita::Input{"text", m});
    vita::msg::Text partial;
    partial.text = "tired tired";
    partial.is_final = false;
    const auto pm = partial.to_message();
    node->on_message(ctx, vita::Input{"text", pm});  // partials are skipped
    node->stop(ctx);

    REQUIRE(ctx.published.size() == 2);
    CHECK(ctx.published[0].first == "counts");
    const auto counts = vita::msg::Record::from_message(ctx.published[0].second).fields;
    CHECK(counts.at("words") == 7);
    CHECK(counts.at("counted") == 5);  // "the" and "was" are default stop words
    CHECK(counts.at("unique") == 4);
    CHECK(counts.at("top") == json::array({{{"word", "tired"}, {"count", 2}}, {{"word", "day"}, {"count", 1}}}));
    CHECK(ctx.published[1].first == "mentions");
    const auto mention = vita::msg::Event::from_message(ctx.published[1].second);
    CHECK(mention.label == "mention");
    CHECK(mention.data.at("word") == "tired");
    CHECK(mention.data.at("count") == 2);

    auto other = lib->create_node();
    CHECK_THROWS_AS(other->configure(defaults_with(c, {{"watch", {"the"}}})), vita::ConfigError);
  }

  // 4. The installed `vita` lists it and runs the example pipeline with it.
  const std::string vita = shell_quote((prefix / "bin" / "vita").string());
  {
    const Run r = run_command("env VITA_PLUGIN_PATH= " + vita + " plugins --path " + shell_quote(build.string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
    CHECK_THAT(r.out, Contains("example.word_counter"));
    CHECK_THAT(r.out, Contains("sensor.text_script"));  // from the install dir
  }
  // plugin_paths = ["build"] is relative to the pipeline file, so it goes next to build/.
  fs::copy_file(kSource / "examples" / "third_party_plugin" / "pipeline.toml", tmp / "pipeline.toml");
  {
    const Run r = run_command("env VITA_PLUGIN_PATH= timeout 60 " + vita + " run " +
                              shell_quote((tmp / "pipeline.toml").string()));
    INFO(r.out);
    REQUIRE(r.status == 0);
  }
  const auto counts = read_jsonl(tmp / "out" / "word-counts.jsonl");
  REQUIRE(counts.size() == 3);
  CHECK(counts[0].at("source") == "words/counts");
  CHECK(counts[0].at("body").at("fields").at("turn") == 1);
  CHECK(counts[2].at("body").at("fields").at("turn") == 3);
  CHECK(counts[2].at("body").at("fields").at("top").at(0) == json({{"word", "tired"}, {"count", 2}}));
  const auto mentions = read_jsonl(tmp / "out" / "mentions.jsonl");
  std::vector<std::string> words;
  for (const auto& e : mentions) words.push_back(e.at("body").at("data").at("word").get<std::string>());
  CHECK(words == std::vector<std::string>{"sleep", "tired", "tired"});

  // 5. A third party that reads TOML files of its own links the installed vita::toml_read
  // and gets VITA's limits and errors.
  const fs::path reader = tmp / "toml_reader";
  fs::create_directories(reader);
  std::ofstream(reader / "CMakeLists.txt") << "cmake_minimum_required(VERSION 3.20)\nproject(reader CXX)\n"
                                              "find_package(vita REQUIRED COMPONENTS toml_read)\n"
                                              "add_executable(reader main.cpp)\n"
                                              "target_link_libraries(reader PRIVATE vita::toml_read)\n";
  std::ofstream(reader / "main.cpp")
      << "#include <vita_toml_read/read.hpp>\n#include <iostream>\n"
         "int main(int, char** argv) {\n"
         "  try { vita::toml_read::parse_file(argv[1]); } catch (const vita::toml_read::Error& e) {\n"
         "    std::cout << e.what() << '\\n'; return 1; }\n  return 0;\n}\n";
  configure_and_build(reader, tmp / "toml_reader_build");
  std::ofstream(tmp / "deep.toml") << "v = " << std::string(200, '[') << "\n";
  const Run deep = run_command(shell_quote((tmp / "toml_reader_build" / "reader").string()) + " " +
                               shell_quote((tmp / "deep.toml").string()));
  CHECK(deep.status == 1);
  CHECK_THAT(deep.out, Contains((tmp / "deep.toml").string() + ":1:") && Contains("nested more than 100 deep"));
}
