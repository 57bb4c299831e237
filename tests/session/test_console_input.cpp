// sensor.console through its real library, reading a file descriptor: what a coachee who
// pastes a long text sends it.
#include "../plugin/test_helpers.hpp"

#include <vita/core/plugin_registry.hpp>
#include <vita/messages.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <unistd.h>

using nlohmann::json;

TEST_CASE("sensor.console passes a pasted line of 16 MB on whole, and the lines around it",
          "[session][console][long]") {
  // Read from a file, every chunk is there at once, so one poll reads all of it: 4,096 reads
  // of 4 KB, each of which once searched the whole pending line again for its end.
  static vita::core::PluginRegistry registry({VITA_PLUGIN_DIR});
  const auto lib = registry.load("sensor.console");
  vita::test::TempDir dir;
  std::string pasted;
  while (pasted.size() < 16 * 1024 * 1024) pasted += "we walked along the old harbour ";
  const auto file = dir.write("answers.txt", "Hello there.\n" + pasted + "\r\nThank you.\n");
  const int fd = ::open(file.c_str(), O_RDONLY);
  REQUIRE(fd >= 0);

  json values = json::object();
  for (const auto& p : lib->contract().params) values[p.name] = p.default_value;
  values["fd"] = fd;
  values["prompt"] = "";
  auto node = lib->create_node();
  node->configure(vita::Params(values));
  vita::testing::RecordingContext ctx;
  node->start(ctx);
  node->on_timer(ctx, 1);
  ::close(fd);

  std::vector<std::string> texts;
  for (const auto& [port, message] : ctx.published)
    if (port == "text") texts.push_back(vita::msg::Text::from_message(message).text);
  REQUIRE(texts.size() == 3);
  CHECK(texts[0] == "Hello there.");
  CHECK(texts[1] == pasted);
  CHECK(texts[2] == "Thank you.");
  REQUIRE_FALSE(ctx.stop_requests.empty());
  CHECK(ctx.stop_requests.back() == "end of input");
}
