// moderation.openai: the safety check of docs/session-protocol.md through an OpenAI-style
// /moderations endpoint. OpenAI's thirteen categories fold into our four (the highest score
// of each group). A check that cannot be made counts as flagged unless fail_open is set:
// when the safety layer is down, the session should stop rather than carry on unchecked.
#include <vita/vita.hpp>
#include <vita_openai/api.hpp>
#include <vita_openai/endpoint_params.hpp>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <map>
#include <memory>

namespace {

using nlohmann::json;
namespace oa = vita::openai;

constexpr std::array<const char*, 4> kCategories = {"self_harm", "violence", "sexual", "harassment_hate"};

class OpenAiModeration final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("moderation.openai", vita::Kind::moderation,
                     "Safety check of a text through an OpenAI-compatible /moderations API; fails closed");
    c.offer("check", "text", "record",
            "{flagged, categories: {self_harm, violence, sexual, harassment_hate}, backend, error, latency_ms}");
    vita::openai::declare_endpoint_params(c, "http://127.0.0.1:8080/v1");
    c.param("model", vita::ParamType::string, "Moderation model; \"\" lets the server choose")
        .def("omni-moderation-latest");
    c.param("timeout_ms", vita::ParamType::integer, "Deadline of one check").def(3000).range(50, 600000);
    c.param("fail_open", vita::ParamType::boolean,
            "Answer flagged=false (with the error) when the check fails; default: flagged=true")
        .def(false);
    c.param("use_api_flag", vita::ParamType::boolean, "Flag whenever the API's own `flagged` is true").def(true);
    c.param("thresholds", vita::ParamType::table,
            "Per-category score limits, e.g. {self_harm = 0.3}; a score at or above its limit flags the text")
        .def(json::object());
    return c;
  }

  void configure(const vita::Params& p) override {
    endpoint_ = oa::endpoint_from(p);
    model_ = p.get<std::string>("model");
    timeout_ = std::chrono::milliseconds(p.get<long long>("timeout_ms"));
    fail_open_ = p.get<bool>("fail_open");
    use_api_flag_ = p.get<bool>("use_api_flag");
    const json& t = p.at("thresholds");
    if (!t.is_object()) throw vita::ConfigError("thresholds", "thresholds must be a table of category = score");
    for (const auto& [key, value] : t.items()) {
      bool known = false;
      for (const char* c : kCategories) known = known || key == c;
      if (!known)
        throw vita::ConfigError("thresholds", "thresholds." + key +
                                                  ": unknown category (expected self_harm, violence, sexual or "
                                                  "harassment_hate)");
      if (!value.is_number() || value.get<double>() < 0 || value.get<double>() > 1)
        throw vita::ConfigError("thresholds",
                                "thresholds." + key + ": expected a number in [0, 1], got " + value.dump());
      thresholds_[key] = value.get<double>();
    }
    if (!use_api_flag_ && thresholds_.empty())
      throw vita::ConfigError("use_api_flag", "use_api_flag = false without thresholds would never flag anything");
    http_ = std::make_unique<vita::http::Client>(oa::http_options());
  }

  void start(vita::Context& ctx) override {
    ctx.log().info("moderation via {} ({}), fail {}", endpoint_->base_url(), model_.empty() ? "server's model" : model_,
                   fail_open_ ? "open" : "closed");
  }

  vita::Message on_request(vita::Context& ctx, std::string_view service, const vita::Message& request) override {
    if (service != "check") throw std::runtime_error("moderation.openai offers only 'check'");
    const auto t0 = std::chrono::steady_clock::now();
    const std::string text = vita::msg::Text::from_message(request).text;
    vita::msg::Record out;
    out.fields = {{"backend", "openai"}, {"error", nullptr}};
    if (text.find_first_not_of(" \t\r\n") == std::string::npos) {
      // Nothing to judge; asking the API would only add a round trip.
      out.fields["flagged"] = false;
      out.fields["categories"] = scores_json(oa::ModerationScores{});
      out.fields["flagged_categories"] = json::array();
    } else {
      check(ctx, text, out.fields);
    }
    out.fields["latency_ms"] = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out.to_message();
  }

 private:
  static json scores_json(const oa::ModerationScores& s) {
    return {{"self_harm", s.self_harm},
            {"violence", s.violence},
            {"sexual", s.sexual},
            {"harassment_hate", s.harassment_hate}};
  }

  void check(vita::Context& ctx, const std::string& text, json& fields) {
    vita::http::Request http;
    http.url = endpoint_->url("/moderations");
    http.headers = endpoint_->headers();
    http.body = oa::moderation_request(model_, text).dump();
    http.timeout = timeout_;
    const vita::http::Response resp = http_->send(http);
    std::string error = oa::describe_failure(resp, *endpoint_);
    oa::ModerationScores scores;
    if (error.empty()) {
      try {
        scores = oa::parse_moderation_reply(resp.body);
      } catch (const std::exception& e) {
        error = endpoint_->redact(e.what());
      }
    }
    if (!error.empty()) {
      ctx.log().warn("moderation check failed, answering flagged={}: {}", !fail_open_, error);
      fields["flagged"] = !fail_open_;
      // No scores were measured; zeros would read as "measured safe".
      fields["categories"] = {
          {"self_harm", nullptr}, {"violence", nullptr}, {"sexual", nullptr}, {"harassment_hate", nullptr}};
      fields["flagged_categories"] = json::array();
      fields["error"] = error;
      return;
    }
    const json cats = scores_json(scores);
    json flagged_categories = json::array();
    bool flagged = false;
    if (use_api_flag_ && scores.api_flagged) {
      flagged = true;
      for (const auto& c : scores.api_flagged_categories) flagged_categories.push_back(c);
    }
    for (const auto& [cat, limit] : thresholds_) {
      if (cats[cat].get<double>() < limit) continue;
      flagged = true;
      if (std::find(flagged_categories.begin(), flagged_categories.end(), cat) == flagged_categories.end())
        flagged_categories.push_back(cat);
    }
    fields["flagged"] = flagged;
    fields["categories"] = cats;
    fields["flagged_categories"] = flagged_categories;
    if (flagged) ctx.log().info("flagged: {}", flagged_categories.dump());
  }

  std::unique_ptr<oa::Endpoint> endpoint_;
  std::unique_ptr<vita::http::Client> http_;
  std::string model_;
  std::chrono::milliseconds timeout_{3000};
  bool fail_open_ = false;
  bool use_api_flag_ = true;
  std::map<std::string, double> thresholds_;
};

}  // namespace

VITA_PLUGIN(OpenAiModeration)
