// vita/testing.hpp, the SDK's test kit: the recording Context, configure_with_defaults (the
// host's own parameter check) and run_node (the host's order of callbacks).
#include <vita/messages.hpp>
#include <vita/testing.hpp>

#include <spdlog/logger.h>
#include <spdlog/sinks/ostream_sink.h>
#include <catch2/catch.hpp>

#include <sstream>

using namespace vita;
using vita::testing::RecordingContext;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

// Records the order of its callbacks on `trace`, echoes text, asks `count` asynchronously
// for each line and publishes the reply, and logs.
class Probe final : public Node {
 public:
  static Contract contract() {
    Contract c("test.probe", Kind::utility, "Records its callbacks");
    c.input("text", "text", "Lines");
    c.output("echo", "text", "The lines back");
    c.output("trace", "event", "Each callback, in order");
    c.call("count", "record", "record", "Counts a line", false);
    c.param("prefix", ParamType::string, "Put before each echo").def("> ");
    c.param("rate", ParamType::integer, "Required").range(1, 10);
    c.param("model", ParamType::path, "A path").def("models/../model.bin");
    return c;
  }

  void configure(const Params& p) override {
    prefix_ = p.get<std::string>("prefix");
    rate_ = p.get<int>("rate");
    model_ = p.get<std::string>("model");
    data_dir_ = p.data_dir();
  }
  void start(Context& ctx) override {
    trace(ctx, "start:" + prefix_ + std::to_string(rate_) + ":" + model_ + ":" + data_dir_.string());
    timer_ = ctx.add_timer(std::chrono::milliseconds(100));
  }
  void on_message(Context& ctx, const Input& in) override {
    const auto t = msg::Text::from_message(in.message);
    trace(ctx, "message:" + t.text);
    msg::Text echo;
    echo.text = prefix_ + t.text;
    ctx.publish("echo", echo.to_message());
    msg::Record r;
    r.fields = {{"line", t.text}};
    ctx.call("count", r.to_message(), std::chrono::milliseconds(50), [this, &ctx](CallResult res) {
      trace(ctx, std::string("reply:") + std::string(to_string(res.status)) +
                     (res.ok() ? ":" + msg::Record::from_message(res.reply).fields.dump() : ""));
    });
    ctx.log().info("saw {}", t.text);
  }
  void on_timer(Context& ctx, int id) override {
    trace(ctx, "timer:" + std::to_string(id));
    ctx.cancel_timer(id);
  }
  void stop(Context& ctx) override {
    trace(ctx, std::string("stop:") + (ctx.stopping() ? "stopping" : "running") + ":" + ctx.stop_reason());
  }

 private:
  void trace(Context& ctx, const std::string& what) {
    msg::Event e;
    e.label = what;
    ctx.publish("trace", e.to_message());
  }
  std::string prefix_;
  int rate_ = 0;
  std::string model_;
  std::filesystem::path data_dir_;
  int timer_ = 0;
};

std::vector<std::string> labels(const RecordingContext& ctx) {
  std::vector<std::string> out;
  for (const auto& e : ctx.on<msg::Event>("trace")) out.push_back(e.label);
  return out;
}

Message text(const std::string& s) {
  msg::Text t;
  t.text = s;
  return t.to_message();
}

CallResult counted(std::string_view, const Message& request) {
  msg::Record reply;
  reply.fields = {{"words", msg::Record::from_message(request).fields.at("line").get<std::string>().size()}};
  CallResult r;
  r.reply = reply.to_message();
  return r;
}

}  // namespace

TEST_CASE("run_node calls configure, start, on_message and stop in the host's order and collects the outputs",
          "[sdk][testing]") {
  RecordingContext ctx(Probe::contract());
  ctx.answer = counted;
  ctx.set_stop_reason("stop requested: script: end of input");
  const auto out = vita::testing::run_node<Probe>({{"rate", 3}}, {{"text", text("hi")}, {"text", text("there")}}, ctx);
  CHECK(labels(ctx) == std::vector<std::string>{"start:> 3:model.bin:", "message:hi", R"(reply:ok:{"words":2})",
                                                "message:there", R"(reply:ok:{"words":5})",
                                                "stop:stopping:stop requested: script: end of input"});
  REQUIRE(out.size() == ctx.published.size());
  std::vector<std::string> echoed;
  for (const auto& [port, m] : out)
    if (port == "echo") echoed.push_back(msg::Text::from_message(m).text);
  CHECK(echoed == std::vector<std::string>{"> hi", "> there"});
  CHECK(ctx.called_services() == std::vector<std::string>{"count", "count"});
  CHECK(ctx.calls.at(1).sync == false);
  CHECK(msg::Record::from_message(ctx.calls.at(1).request).fields.at("line") == "there");
}

TEST_CASE("the recording context keeps log lines, timers and stop requests", "[sdk][testing]") {
  RecordingContext ctx(Probe::contract(), "probe");
  Probe node;
  node.configure(
      vita::testing::configure_with_defaults(Probe::contract(), {{"rate", 1}}, "/opt/vita/share/vita/probe"));
  node.start(ctx);
  CHECK(labels(ctx).at(0) == "start:> 1:model.bin:/opt/vita/share/vita/probe");
  REQUIRE(ctx.active_timers() == std::vector<int>{1});
  CHECK(ctx.timers.at(0).period == std::chrono::milliseconds(100));
  ctx.fire_timer(node, 1);
  CHECK(labels(ctx).back() == "timer:1");
  CHECK(ctx.active_timers().empty());
  CHECK_THROWS_WITH(ctx.fire_timer(node, 1), Contains("no active timer 1"));
  CHECK_THROWS_WITH(ctx.add_timer(std::chrono::nanoseconds(0)), Contains("timer period must be positive"));

  node.on_message(ctx, Input{"text", text("hello")});
  REQUIRE(ctx.log_lines().size() == 1);
  CHECK(ctx.log_lines()[0].level == spdlog::level::info);
  CHECK(ctx.log_lines()[0].text == "saw hello");
  CHECK(ctx.logs() == "saw hello\n");
  ctx.log().debug("and {} more", 2);
  CHECK(ctx.logs() == "saw hello\nand 2 more\n");
  CHECK(ctx.node_id() == "probe");

  ctx.request_stop("done");
  ctx.request_stop("really");
  CHECK(ctx.stop_requests == std::vector<std::string>{"done", "really"});
  CHECK_FALSE(ctx.stopping());
  const std::stop_token token = ctx.stop_token();
  ctx.begin_stop();
  CHECK(token.stop_requested());
  CHECK(ctx.stopping());
}

TEST_CASE("calls with a handler wait for the test's reply, and call_sync is answered at once", "[sdk][testing]") {
  RecordingContext ctx(Probe::contract());
  Probe node;
  node.configure(vita::testing::configure_with_defaults(Probe::contract(), {{"rate", 1}}));
  node.on_message(ctx, Input{"text", text("one")});
  node.on_message(ctx, Input{"text", text("three")});
  // Nothing ran inside call(): the host never runs a handler there.
  CHECK(labels(ctx) == std::vector<std::string>{"message:one", "message:three"});
  REQUIRE(ctx.held_calls() == 2);
  CHECK(msg::Record::from_message(ctx.next_held_call().request).fields.at("line") == "one");
  ctx.reply_next({CallResult::Status::timeout, {}, "no reply in 50 ms"});
  CHECK(labels(ctx).back() == "reply:timeout");
  // Without an answer a call gets what an unwired optional call gets.
  ctx.reply_next();
  CHECK(labels(ctx).back() == "reply:not_connected");
  CHECK(ctx.held_calls() == 0);
  CHECK_THROWS_WITH(ctx.reply_next(), Contains("no call waiting"));

  ctx.answer = counted;
  msg::Record request;
  request.fields = {{"line", "four"}};
  const CallResult r = ctx.call_sync("count", request.to_message(), std::chrono::milliseconds(10));
  CHECK(ctx.calls.back().sync);
  REQUIRE(r.ok());
  CHECK(msg::Record::from_message(r.reply).fields.at("words") == 4);
  CHECK(ctx.held_calls() == 0);
}

TEST_CASE("given a contract, the recording context refuses what the host refuses", "[sdk][testing]") {
  RecordingContext ctx(Probe::contract(), "probe");
  CHECK_THROWS_WITH(ctx.publish("nowhere", text("x")), "node 'probe' has no output port 'nowhere'");
  CHECK_THROWS_WITH(ctx.call_sync("other", text("x"), std::chrono::milliseconds(1)),
                    "node 'probe' does not declare a call to 'other'");
  Probe node;
  CHECK_THROWS_WITH(
      vita::testing::run_node(node, vita::testing::configure_with_defaults(Probe::contract(), {{"rate", 2}}),
                              {{"audio", text("x")}}, ctx),
      "plugin 'test.probe' has no input 'audio'");
  RecordingContext anything;
  anything.publish("nowhere", text("x"));
  CHECK(anything.published.size() == 1);
}

TEST_CASE("configure_with_defaults fills in defaults and refuses values as the host does", "[sdk][testing]") {
  const Contract c = Probe::contract();
  const Params p = vita::testing::configure_with_defaults(c, {{"rate", 10}, {"prefix", ""}});
  CHECK(p.raw() == json{{"rate", 10}, {"prefix", ""}, {"model", "model.bin"}});
  CHECK(p.data_dir().empty());

  auto refusal = [&](const json& values) {
    try {
      vita::testing::configure_with_defaults(c, values);
    } catch (const ConfigError& e) {
      return e.key() + " | " + e.what();
    }
    return std::string("accepted");
  };
  CHECK(refusal({{"rate", 11}}) == "rate | plugin 'test.probe': parameter 'rate': expected integer in [1, 10], got 11");
  CHECK(
      refusal(json::object()) ==
      "rate | plugin 'test.probe': parameter 'rate': missing required parameter 'rate' (integer in [1, 10]: Required)");
  CHECK(refusal({{"rate", 1}, {"speed", 2}}) ==
        "speed | plugin 'test.probe': parameter 'speed': unknown parameter 'speed' for plugin 'test.probe'; declared: "
        "prefix, rate, model");
  // Every refusal at once, given values first, as the host lists them.
  CHECK(refusal({{"prefix", 3}}) ==
        "prefix | plugin 'test.probe': parameter 'prefix': expected string, got 3; "
        "parameter 'rate': missing required parameter 'rate' (integer in [1, 10]: Required)");
  CHECK_THROWS_AS(vita::testing::configure_with_defaults(c, json::array({1})), std::invalid_argument);
}

TEST_CASE("resolve_params hands path values to the host's resolver and reports what it refuses", "[sdk][contract]") {
  const Contract c = Probe::contract();
  std::vector<std::string> seen;
  const auto r = resolve_params(c, {{"rate", 2}, {"model", "{nowhere}/m.bin"}},
                                [&](const ParamSpec& spec, const std::string& value, bool is_default) -> std::string {
                                  seen.push_back(spec.name + "=" + value + (is_default ? " (default)" : ""));
                                  throw ConfigError(spec.name, "no such placeholder");
                                });
  CHECK(seen == std::vector<std::string>{"model={nowhere}/m.bin"});
  REQUIRE(r.errors.size() == 1);
  CHECK(r.errors[0].name == "model");
  CHECK(r.errors[0].given);
  CHECK(r.errors[0].message == "no such placeholder");
  CHECK_FALSE(r.values.contains("model"));
  CHECK(r.values.at("rate") == 2);

  seen.clear();
  const auto d = resolve_params(c, {{"rate", 2}}, [&](const ParamSpec&, const std::string& value, bool is_default) {
    seen.push_back(value + (is_default ? " (default)" : ""));
    return "/base/" + value;
  });
  CHECK(d.ok());
  CHECK(seen == std::vector<std::string>{"models/../model.bin (default)"});
  CHECK(d.values.at("model") == "/base/models/../model.bin");
}

TEST_CASE("RecordingContext forwards log lines at or above a level to a sink and still records them all",
          "[sdk][testing]") {
  std::ostringstream out;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(out);
  sink->set_pattern("%l: %v");
  vita::testing::RecordingContext ctx("moderation");
  ctx.forward_logs(sink, spdlog::level::warn);
  ctx.log().info("loaded {} rules", 12);
  ctx.log().warn("rule {} never matches", "r7");
  ctx.log().error("cannot read {}", "x.toml");
  ctx.log().flush();
  CHECK(out.str() == "warning: rule r7 never matches\nerror: cannot read x.toml\n");
  CHECK(ctx.logs() == "loaded 12 rules\nrule r7 never matches\ncannot read x.toml\n");
}
