// moderation.local's `check` on long texts, the real plugin with its built-in rules: what a
// coachee who pastes a long text into a typed session costs the screen. The tree waits 5 s for
// the check, so the cost must stay linear in the length with a small constant.
#include "../plugin/test_helpers.hpp"
#include "node_bench.hpp"

#include <vita/vita.hpp>

#include <cstdio>

namespace vita_bench {

namespace {

using nlohmann::json;

// Ordinary answers, with punctuation, apostrophes and the words the rules' frames begin with
// ("I", "my", "we"), repeated up to the size.
const std::vector<std::string> kProse = {
    "I went for a long walk by the river with my sister on Sunday. ",
    "Um, well, I think the best part was the coffee with my colleague Anna's friend, we laughed a lot! ",
    "I wasn't sure, but my neighbour's son helped me carry the shopping up the stairs; ",
    "We sat in the garden in the evening and watched the swallows, it was so calm. ",
    "I'm proud of it, and I don't know why I'd never tried it before? ",
};

std::string repeated(const std::vector<std::string>& parts, std::size_t bytes) {
  std::string s;
  for (std::size_t i = 0; s.size() < bytes; ++i) s += parts[i % parts.size()];
  return s;
}

}  // namespace

json run_moderation_check(const Settings& settings) {
  const std::size_t bytes = 1024 * 1024;
  const int rounds = settings.quick ? 1 : 5;
  auto node = configured_node("moderation.local", json::object());
  vita::testing::RecordingContext ctx;
  // Shapes of a pasted megabyte: prose; one sentence with no end (every pattern may span it);
  // one "word" with no space at all; and a run of possessives ("anna's anna's ...").
  const std::vector<std::pair<std::string, std::string>> texts = {
      {"prose", repeated(kProse, bytes)},
      {"one_sentence", repeated({"we walked along the old harbour "}, bytes)},
      {"one_word", std::string(bytes, 'a')},
      {"possessives", repeated({"anna's "}, bytes)},
  };

  std::printf("\n== moderation.local check of a 1 MB text (the plugin, %d rounds per text) ==\n", rounds);
  std::printf("  %-58s %6s %10s %10s %10s\n", "", "n", "p50 us", "p99 us", "max us");
  json result;
  result["plugin"] = "moderation.local, loaded from " VITA_BENCH_REAL_PLUGIN_DIR;
  result["bytes"] = bytes;
  for (const auto& [name, text] : texts) {
    vita::msg::Text request;
    request.text = text;
    const auto message = request.to_message();
    std::vector<double> samples;
    for (int r = 0; r < rounds; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto reply = node->on_request(ctx, "check", message);
      samples.push_back(us_since(t0));
      if (vita::msg::Record::from_message(reply).fields.value("flagged", true))
        throw std::runtime_error("moderation.local flagged the benign " + name + " text");
    }
    json& r = result["texts"][name];
    r.update(to_json(summarize(samples)));
    print_stats_row(name.c_str(), r);
  }
  return result;
}

}  // namespace vita_bench
