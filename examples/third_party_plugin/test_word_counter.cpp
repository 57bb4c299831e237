// example.word_counter's unit test: the node driven as the host drives it, with nothing but
// the installed SDK's test kit (vita/testing.hpp, target vita::testing) and Catch2.
#define CATCH_CONFIG_MAIN
#include "word_counter.hpp"

#include <vita/testing.hpp>

#include <catch2/catch.hpp>

using nlohmann::json;
using vita::testing::PortMessages;

namespace {

vita::Message line(const std::string& text, bool is_final = true) {
  vita::msg::Text t;
  t.text = text;
  t.is_final = is_final;
  return t.to_message();
}

}  // namespace

TEST_CASE("word_counter counts a turn's words and reports a watched one", "[word_counter]") {
  vita::testing::RecordingContext ctx(example::WordCounter::contract(), "words");
  const PortMessages out = vita::testing::run_node<example::WordCounter>(
      {{"watch", {"tired"}}, {"top_n", 2}},
      {{"text", line("Tired, so tired. The day was long")}, {"text", line("tired tired", false)}}, ctx);

  // The partial transcript is skipped: one record and one mention, in that order.
  REQUIRE(out.size() == 2);
  CHECK(out[0].first == "counts");
  CHECK(out[1].first == "mentions");
  const json counts = ctx.on<vita::msg::Record>("counts").at(0).fields;
  CHECK(counts.at("words") == 7);
  CHECK(counts.at("counted") == 5);  // "the" and "was" are default stop words
  CHECK(counts.at("unique") == 4);
  CHECK(counts.at("top") == json::array({{{"word", "tired"}, {"count", 2}}, {{"word", "day"}, {"count", 1}}}));
  const auto mention = ctx.on<vita::msg::Event>("mentions").at(0);
  CHECK(mention.label == "mention");
  CHECK(mention.data.at("word") == "tired");
  CHECK(mention.data.at("count") == 2);
  // start() and stop() log what the node does.
  CHECK(ctx.logs() == "counting words; watching 1 word(s)\n1 turn(s), 5 counted word(s), 4 distinct\n");
}

TEST_CASE("word_counter's parameters are checked as the host checks them", "[word_counter]") {
  const vita::Contract c = example::WordCounter::contract();
  // The contract's own checks, before configure() runs...
  CHECK_THROWS_AS(vita::testing::configure_with_defaults(c, {{"top_n", 500}}), vita::ConfigError);
  CHECK_THROWS_AS(vita::testing::configure_with_defaults(c, {{"watch", "tired"}}), vita::ConfigError);
  // ...and configure()'s, for what a contract cannot say: a watched stop word.
  example::WordCounter node;
  try {
    node.configure(vita::testing::configure_with_defaults(c, {{"watch", {"the"}}}));
    FAIL("a watched stop word was accepted");
  } catch (const vita::ConfigError& e) {
    CHECK(e.key() == "watch");
  }
}
