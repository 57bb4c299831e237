#include <vita/contract.hpp>

#include <catch2/catch.hpp>

#include <limits>

using namespace vita;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {
ParamSpec spec(ParamType type) {
  ParamSpec s;
  s.name = "p";
  s.type = type;
  return s;
}
}  // namespace

TEST_CASE("check_param: boolean", "[sdk][contract]") {
  const auto s = spec(ParamType::boolean);
  CHECK(check_param(s, true).empty());
  CHECK(check_param(s, 1) == "expected boolean, got 1");
  CHECK(check_param(s, "true") == "expected boolean, got \"true\"");
}

TEST_CASE("check_param: integer with range", "[sdk][contract]") {
  auto s = spec(ParamType::integer);
  s.range(1, 48000);
  CHECK(check_param(s, 16000).empty());
  CHECK(check_param(s, 1).empty());
  CHECK(check_param(s, 48000).empty());
  CHECK(check_param(s, 0) == "expected integer in [1, 48000], got 0");
  CHECK(check_param(s, 48001) == "expected integer in [1, 48000], got 48001");
  CHECK(check_param(s, 2.5) == "expected integer in [1, 48000], got 2.5");
  CHECK(check_param(s, "fast") == "expected integer in [1, 48000], got \"fast\"");
  auto lo = spec(ParamType::integer);
  lo.at_least(0);
  CHECK(check_param(lo, -1) == "expected integer >= 0, got -1");
  auto hi = spec(ParamType::integer);
  hi.max = 10;
  CHECK(check_param(hi, 11) == "expected integer <= 10, got 11");
  CHECK(check_param(spec(ParamType::integer), -7).empty());
}

TEST_CASE("ranges print integers as integers and numbers as short decimals", "[sdk][contract]") {
  auto port = spec(ParamType::integer);
  port.range(1, 65535);
  CHECK(range_text(port) == " in [1, 65535]");
  auto big = spec(ParamType::integer);
  big.range(0, 2147483647);
  CHECK(check_param(big, -1) == "expected integer in [0, 2147483647], got -1");
  auto rate = spec(ParamType::number);
  rate.range(0.001, 1e6);
  CHECK(range_text(rate) == " in [0.001, 1000000]");
  CHECK(check_param(rate, 0) == "expected number in [0.001, 1000000], got 0");
  auto gain = spec(ParamType::number);
  gain.at_least(-2.5);
  CHECK(range_text(gain) == " >= -2.5");
  auto fraction = spec(ParamType::number_list);
  fraction.max = 0.1;
  CHECK(range_text(fraction) == " <= 0.1");
  CHECK(range_text(spec(ParamType::number)).empty());
  auto tiny = spec(ParamType::number);
  tiny.range(1e-12, 1e300);  // far from 1: scientific, still the shortest text of the value
  CHECK(range_text(tiny) == " in [1e-12, 1e+300]");
}

TEST_CASE("check_param: number accepts integers and rejects non-finite", "[sdk][contract]") {
  auto s = spec(ParamType::number);
  s.range(0.0, 1.0);
  CHECK(check_param(s, 0.5).empty());
  CHECK(check_param(s, 1).empty());  // an integer in the file is a number
  CHECK(check_param(s, 1.5) == "expected number in [0, 1], got 1.5");
  CHECK(check_param(s, "0.5") == "expected number in [0, 1], got \"0.5\"");
  CHECK_FALSE(check_param(spec(ParamType::number), std::numeric_limits<double>::infinity()).empty());
  CHECK_FALSE(check_param(spec(ParamType::number), nullptr).empty());
}

TEST_CASE("check_param: string with choices", "[sdk][contract]") {
  auto s = spec(ParamType::string);
  CHECK(check_param(s, "anything").empty());
  CHECK(check_param(s, "").empty());
  CHECK(check_param(s, 3) == "expected string, got 3");
  s.one_of({"en", "de"});
  CHECK(check_param(s, "de").empty());
  CHECK(check_param(s, "fr") == "expected one of \"en\", \"de\", got \"fr\"");
}

TEST_CASE("check_param: path", "[sdk][contract]") {
  const auto s = spec(ParamType::path);
  CHECK(check_param(s, "models/dqn.pt").empty());
  CHECK(check_param(s, "").empty());  // "" means unset (optional model files and the like)
  CHECK(check_param(s, false) == "expected path, got false");
}

TEST_CASE("check_param: lists", "[sdk][contract]") {
  const auto strings = spec(ParamType::string_list);
  CHECK(check_param(strings, json::array({"a", "b"})).empty());
  CHECK(check_param(strings, json::array()).empty());
  CHECK(check_param(strings, "a") == "expected list of strings, got \"a\"");
  CHECK(check_param(strings, json::array({"a", 2})) == "expected list of strings, got element 2");

  auto numbers = spec(ParamType::number_list);
  CHECK(check_param(numbers, json::array({1, 2.5})).empty());
  CHECK(check_param(numbers, json::array({1, "x"})) == "expected list of numbers, got element \"x\"");
  numbers.range(0, 1);
  CHECK(check_param(numbers, json::array({0.2, 3})) == "expected list of numbers each in [0, 1], got element 3");
}

TEST_CASE("check_param: table", "[sdk][contract]") {
  const auto s = spec(ParamType::table);
  CHECK(check_param(s, json::object()).empty());
  CHECK(check_param(s, json{{"a", 1}}).empty());
  CHECK(check_param(s, json::array()) == "expected table, got []");
}

TEST_CASE("Params::get converts and names the key on failure", "[sdk][contract]") {
  Params p(json{{"rate", 16000}, {"name", "mic"}});
  CHECK(p.has("rate"));
  CHECK(p.get<int>("rate") == 16000);
  CHECK(p.get<double>("rate") == 16000.0);
  try {
    p.get<int>("name");
    FAIL("a string converted to int");
  } catch (const ConfigError& e) {
    CHECK(e.key() == "name");
    CHECK_THAT(e.what(), Contains("parameter 'name'"));
  }
  try {
    p.at("missing");
    FAIL("an undeclared parameter was found");
  } catch (const ConfigError& e) {
    CHECK(e.key() == "missing");
    CHECK_THAT(e.what(), Contains("not declared"));
  }
}

TEST_CASE("kind names round trip", "[sdk][contract]") {
  for (auto k : {Kind::sensor, Kind::detector, Kind::policy, Kind::language, Kind::actuator, Kind::utility})
    CHECK(kind_from_string(to_string(k)) == k);
  CHECK_FALSE(kind_from_string("sensors").has_value());
}

TEST_CASE("contract to_json describes everything a tool shows", "[sdk][contract]") {
  Contract c("detector.mood", Kind::detector, "estimates mood from prosody");
  c.version = "1.2.0";
  c.input("features", "features", "prosody features");
  c.optional_input("text", "text", "transcript, improves the estimate");
  c.output("mood", "event", "mood estimates");
  c.offer("reset", "record", "record", "forget the history");
  c.call("lexicon", "text", "record", "looks words up", false);
  c.param("window", ParamType::integer, "frames per estimate").def(10).range(1, 100);
  c.param("model", ParamType::path, "model file");
  c.param("lang", ParamType::string, "language").def("en").one_of({"en", "de"});

  CHECK(c.find_input("text") != nullptr);
  CHECK(c.find_input("mood") == nullptr);
  CHECK(c.find_output("mood") != nullptr);
  CHECK(c.find_offer("reset") != nullptr);
  CHECK(c.find_call("lexicon") != nullptr);
  CHECK(c.find_param("model")->required());
  CHECK_FALSE(c.find_param("window")->required());

  const json j = to_json(c);
  CHECK(j.at("name") == "detector.mood");
  CHECK(j.at("kind") == "detector");
  CHECK(j.at("summary") == "estimates mood from prosody");
  CHECK(j.at("version") == "1.2.0");
  REQUIRE(j.at("inputs").size() == 2);
  CHECK(j.at("inputs")[0] ==
        json({{"name", "features"}, {"type", "features"}, {"doc", "prosody features"}, {"required", true}}));
  CHECK(j.at("inputs")[1].at("required") == false);
  REQUIRE(j.at("outputs").size() == 1);
  CHECK(j.at("outputs")[0] == json({{"name", "mood"}, {"type", "event"}, {"doc", "mood estimates"}}));
  CHECK(j.at("offers")[0].at("request") == "record");
  CHECK(j.at("offers")[0].at("reply") == "record");
  CHECK(j.at("calls")[0].at("name") == "lexicon");
  CHECK(j.at("calls")[0].at("required") == false);
  REQUIRE(j.at("params").size() == 3);
  const json window = j.at("params")[0];
  CHECK(window.at("type") == "integer");
  CHECK(window.at("default") == 10);
  CHECK(window.at("min") == 1.0);
  CHECK(window.at("max") == 100.0);
  CHECK(window.at("required") == false);
  const json model = j.at("params")[1];
  CHECK(model.at("required") == true);
  CHECK_FALSE(model.contains("default"));
  CHECK(model.at("type") == "path");
  CHECK(j.at("params")[2].at("choices") == json({"en", "de"}));
}

TEST_CASE("a service's accepted and returned values are declared on the offer and listed in the JSON",
          "[sdk][contract]") {
  Contract c("language.mine", Kind::language, "lines");
  c.offer("generate", "record", "utterance", "a line").accepting("fields.action", {"summarise", "closing"});
  c.offer("decide", "record", "action", "an action").returning("action", {"follow_up"});
  c.offer("free", "record", "record", "anything");

  const auto& accepts = c.find_offer("generate")->accepts;
  CHECK(accepts.declared());
  CHECK(accepts.allows("closing"));
  CHECK_FALSE(accepts.allows("introduction"));
  CHECK_FALSE(c.find_offer("free")->accepts.declared());
  CHECK(c.find_offer("free")->accepts.allows("anything at all"));

  const json j = to_json(c);
  CHECK(j.at("offers")[0].at("accepts") == json({{"field", "fields.action"}, {"values", {"summarise", "closing"}}}));
  CHECK_FALSE(j.at("offers")[0].contains("returns"));
  CHECK(j.at("offers")[1].at("returns") == json({{"field", "action"}, {"values", {"follow_up"}}}));
  CHECK_FALSE(j.at("offers")[2].contains("accepts"));
}
