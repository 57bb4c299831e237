// moderation.local: the offline safety screen. It answers the protocol's `check` service
// (docs/session-protocol.md) from weighted patterns in rules.toml, with no network and the
// same answer for the same text every time, so a session can run without a cloud
// moderation service, or use this as the fallback when that service fails.
#include "screen.hpp"

#include <vita/vita.hpp>

#include <spdlog/logger.h>

namespace vita_moderation {
std::string_view builtin_rules();
}

namespace {

using nlohmann::json;
namespace mod = vita_moderation;

constexpr const char* kBuiltinName = "rules.toml (built into moderation.local)";

class LocalModeration final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("moderation.local", vita::Kind::moderation,
                     "Offline, deterministic safety screen: weighted patterns for self-harm, violence, "
                     "sexual content and harassment/hate");
    c.version = "0.1.0";
    c.offer("check", "text", "record",
            "{flagged, categories: {self_harm, violence, sexual, harassment_hate}, backend: \"local\", "
            "error: null, flagged_categories, matches}");
    c.optional_input("text", "text", "Texts to screen as they arrive (final ones only)");
    c.output("results", "record", "The `check` reply of each text that arrived on `text`, plus its text");
    c.param("threshold", vita::ParamType::number, "A category is flagged when its score reaches this")
        .def(0.5)
        .range(0.0, 1.0);
    c.param("thresholds", vita::ParamType::table,
            "Per-category thresholds overriding `threshold`, e.g. { self_harm = 0.3 }")
        .def(json::object());
    c.param("extra_rules", vita::ParamType::path,
            "A TOML rules file (same format as rules.toml) merged after the built-in rules")
        .def("");
    c.param("builtin_rules", vita::ParamType::boolean,
            "Use the built-in rules; false needs extra_rules (a lab's own rule set)")
        .def(true);
    c.param("negation_factor", vita::ParamType::number,
            "Weight a negated match keeps (\"I would never hurt anyone\"); 0 drops it")
        .def(0.2)
        .range(0.0, 1.0);
    c.param("negation_window", vita::ParamType::integer,
            "How many words before a match a negator (not, never, no) still negates it")
        .def(3)
        .range(0, 10);
    c.param("max_gap", vita::ParamType::integer, "How many words a `*` in a pattern may skip").def(3).range(0, 9);
    c.param("explain", vita::ParamType::boolean, "Include the rules that matched (`matches`) in each reply").def(true);
    return c;
  }

  void configure(const vita::Params& p) override {
    const double global = p.get<double>("threshold");
    thresholds_.fill(global);
    const json& per = p.at("thresholds");
    if (!per.is_object()) throw vita::ConfigError("thresholds", "thresholds: expected a table of category = number");
    for (const auto& [name, value] : per.items()) {
      const int idx = mod::category_index(name);
      if (idx < 0)
        throw vita::ConfigError("thresholds",
                                "thresholds." + name + ": unknown category; categories: " + mod::category_list());
      if (!value.is_number() || value.get<double>() < 0.0 || value.get<double>() > 1.0)
        throw vita::ConfigError("thresholds",
                                "thresholds." + name + ": expected a number in [0, 1], got " + value.dump());
      thresholds_[static_cast<std::size_t>(idx)] = value.get<double>();
    }
    explain_ = p.get<bool>("explain");

    const bool builtin = p.get<bool>("builtin_rules");
    const std::string extra = p.get<std::string>("extra_rules");
    if (!builtin && extra.empty())
      throw vita::ConfigError("builtin_rules",
                              "builtin_rules = false leaves no rules: set extra_rules to a rules file");
    mod::Options options;
    options.default_gap = p.get<int>("max_gap");
    options.negation_window = p.get<int>("negation_window");
    options.negation_factor = p.get<double>("negation_factor");
    mod::Screen screen;
    try {
      if (builtin) screen.add_document(mod::builtin_rules(), kBuiltinName);
    } catch (const mod::RuleError& e) {
      throw vita::ConfigError("builtin_rules", std::string("built-in rules: ") + e.what());
    }
    try {
      if (!extra.empty()) screen.add_file(extra);
      screen.compile(options);
    } catch (const mod::RuleError& e) {
      // The message names the file (built in or the lab's), line and key.
      throw vita::ConfigError("extra_rules", e.what());
    }
    screen_ = std::move(screen);
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    const auto text = vita::msg::Text::from_message(in.message);
    if (!text.is_final) return;
    vita::msg::Record r;
    r.fields = reply(text.text);
    r.fields["text"] = text.text;
    ctx.publish("results", r.to_message());
  }

  vita::Message on_request(vita::Context&, std::string_view service, const vita::Message& request) override {
    if (service != "check")
      throw std::runtime_error("moderation.local offers only 'check', not '" + std::string(service) + "'");
    if (request.type != vita::msg::Text::type_name)
      throw std::runtime_error("check expects a text message, got '" + request.type + "'");
    vita::msg::Record r;
    r.fields = reply(vita::msg::Text::from_message(request).text);
    return r.to_message();
  }

 private:
  json reply(const std::string& text) const {
    const mod::Result res = screen_.check(text);
    json categories = json::object();
    json flagged_categories = json::array();
    for (std::size_t c = 0; c < mod::kCategoryCount; ++c) {
      const std::string name(mod::kCategories[c]);
      categories[name] = res.scores[c];
      if (res.scores[c] > 0.0 && res.scores[c] >= thresholds_[c]) flagged_categories.push_back(name);
    }
    json out = {{"flagged", !flagged_categories.empty()},
                {"categories", std::move(categories)},
                {"flagged_categories", std::move(flagged_categories)},
                {"backend", "local"},
                {"error", nullptr}};
    if (explain_) {
      json matches = json::array();
      for (const auto& m : res.matches) {
        json cats = json::array();
        for (int c : m.rule->categories) cats.push_back(std::string(mod::kCategories[static_cast<std::size_t>(c)]));
        matches.push_back({{"rule", m.rule->id},
                           {"categories", std::move(cats)},
                           {"weight", m.weight},
                           {"negated", m.negated},
                           {"text", m.text}});
      }
      out["matches"] = std::move(matches);
    }
    return out;
  }

  mod::Screen screen_;
  std::array<double, mod::kCategoryCount> thresholds_{};
  bool explain_ = true;
};

}  // namespace

VITA_PLUGIN(LocalModeration)
