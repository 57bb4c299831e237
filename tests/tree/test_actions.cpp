#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;

TEST_CASE("Publish substitutes blackboard values keeping their types") {
  SpecBuilder b;
  b.node("main", "Publish",
         {{"topic", "say"},
          {"message", "event"},
          {"body",
           {{"count", "{n}"},
            {"who", "hi {name}!"},
            {"obj", "{obj}"},
            {"literal", "{{n}} and {{"},
            {"mixed", "n={n}, pi={pi}, obj={obj}"},
            {"gone", "{nope}"},
            {"gone_text", "x{nope}y"},
            {"list", {"{n}", "a", 5}},
            {"nested", {{"deep", "{name}"}}},
            {"flag", "{flag}"}}}});
  Harness h(b.spec, {}, {{"n", 3}, {"name", "Ada"}, {"obj", {{"k", 1}}}, {"pi", 2.5}, {"flag", true}});
  CHECK(h.tick() == Status::success);
  REQUIRE(h.io.published.size() == 1);
  const auto& p = h.io.published[0];
  CHECK(p.topic == "say");
  CHECK(p.message.type == "event");
  const json& body = p.message.body.json();
  CHECK(body["count"].is_number_integer());
  CHECK(body["count"] == 3);
  CHECK(body["who"] == "hi Ada!");
  CHECK(body["obj"] == json{{"k", 1}});
  CHECK(body["literal"] == "{n} and {");
  CHECK(body["mixed"] == "n=3, pi=2.5, obj={\"k\":1}");
  CHECK(body["gone"].is_null());
  CHECK(body["gone_text"] == "xy");
  CHECK(body["list"] == json{3, "a", 5});
  CHECK(body["nested"]["deep"] == "Ada");
  CHECK(body["flag"] == true);
}

TEST_CASE("Substitution walks into stored objects and arrays with dotted keys") {
  SpecBuilder b;
  b.node("main", "Publish",
         {{"topic", "say"},
          {"body",
           {{"text", "{answer.body.text}"},
            {"quote", "You said: {answer.body.text}"},
            {"first", "{answer.body.words.0}"},
            {"dotted", "{a.b}"},
            {"past_end", "{answer.body.words.7}"},
            {"through_scalar", "{answer.body.text.x}"}}}});
  Harness h(b.spec, {},
            {{"answer", {{"body", {{"text", "a walk"}, {"words", {"a", "walk"}}}}}}, {"a.b", "as written"}});
  CHECK(h.tick() == Status::success);
  const json& body = h.io.published.at(0).message.body.json();
  CHECK(body["text"] == "a walk");
  CHECK(body["quote"] == "You said: a walk");
  CHECK(body["first"] == "a");
  CHECK(body["dotted"] == "as written");  // a key containing dots is found as written first
  CHECK(body["past_end"].is_null());
  CHECK(body["through_scalar"].is_null());
}

TEST_CASE("Publish defaults to an empty record") {
  SpecBuilder b;
  b.node("main", "Publish", {{"topic", "ping"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::success);
  REQUIRE(h.io.published.size() == 1);
  CHECK(h.io.published[0].message.type == "record");
  CHECK(h.io.published[0].message.body == json::object());
}

TEST_CASE("SetBlackboard set, add, append and erase") {
  auto run = [](json args, json bb) {
    SpecBuilder b;
    b.node("main", "SetBlackboard", std::move(args));
    auto h = std::make_unique<Harness>(b.spec, core::bt::LeafRegistry{}, std::move(bb));
    const Status s = h->tick();
    return std::make_pair(s, h->tree->blackboard().get("k"));
  };
  using P = std::pair<Status, json>;
  CHECK(run({{"key", "k"}, {"value", "{src}"}}, {{"src", {1, 2}}}) == P{Status::success, {1, 2}});
  CHECK(run({{"key", "k"}, {"value", "week {w}"}}, {{"w", 2}}) == P{Status::success, "week 2"});
  CHECK(run({{"key", "k"}, {"value", 4}, {"op", "add"}}, {{"k", 3}}) == P{Status::success, 7});
  CHECK(run({{"key", "k"}, {"value", 4}, {"op", "add"}}, {{"k", 3}}).second.is_number_integer());
  CHECK(run({{"key", "k"}, {"value", 0.5}, {"op", "add"}}, {{"k", 3}}) == P{Status::success, 3.5});
  CHECK(run({{"key", "k"}, {"value", "{d}"}, {"op", "add"}}, {{"d", 2}}) == P{Status::success, 2});
  CHECK(run({{"key", "k"}, {"value", 1}, {"op", "add"}}, {{"k", "x"}}) == P{Status::failure, "x"});
  CHECK(run({{"key", "k"}, {"value", "a"}, {"op", "append"}}, json::object()) == P{Status::success, {"a"}});
  CHECK(run({{"key", "k"}, {"value", 3}, {"op", "append"}}, {{"k", {1, 2}}}) == P{Status::success, {1, 2, 3}});
  CHECK(run({{"key", "k"}, {"value", "b"}, {"op", "append"}}, {{"k", "a"}}) == P{Status::success, "ab"});
  CHECK(run({{"key", "k"}, {"value", 1}, {"op", "append"}}, {{"k", 5}}) == P{Status::failure, 5});
  CHECK(run({{"key", "k"}, {"op", "erase"}}, {{"k", 5}}) == P{Status::success, nullptr});
}

TEST_CASE("Wait runs until its time has passed without blocking") {
  SpecBuilder b;
  b.node("main", "Wait", {{"ms", 100}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  h.clock.advance(99);
  CHECK(h.tick() == Status::running);
  h.clock.advance(1);
  CHECK(h.tick() == Status::success);
  CHECK(h.tick() == Status::running);  // a new run waits again

  SpecBuilder z;
  z.node("main", "Wait", {{"ms", 0}});
  Harness hz(z.spec);
  CHECK(hz.tick() == Status::success);
}

TEST_CASE("Log writes the substituted text at its level") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"a", "b"})
      .node("a", "Log", {{"text", "hello {name}, {{braces}}"}, {"level", "warn"}})
      .node("b", "Log", {{"text", "plain"}});
  Harness h(b.spec, {}, {{"name", "Ada"}});
  CHECK(h.tick() == Status::success);
  const auto lines = h.log_lines();
  REQUIRE(lines.size() == 2);
  CHECK_THAT(lines[0], Catch::StartsWith("warning hello Ada, {braces}"));
  CHECK_THAT(lines[1], Catch::StartsWith("info plain"));
}

TEST_CASE("WaitMessage takes a queued message and stores it") {
  SpecBuilder b;
  b.node("main", "WaitMessage", {{"topic", "asr/text"}, {"store", "heard"}});
  Harness h(b.spec);
  h.io.feed("asr/text", {{"text", "hi"}}, "text");
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("heard") == json{{"type", "text"}, {"body", {{"text", "hi"}}}, {"seq", 1}, {"source", "asr/text"}});
  CHECK(h.tick() == Status::running);  // that message is used up
}

TEST_CASE("WaitMessage with match skips and consumes other messages") {
  SpecBuilder b;
  b.node("main", "WaitMessage",
         {{"topic", "nlu/event"}, {"store", "m"}, {"match", {{"label", "yes"}, {"user", "{who}"}}}});
  Harness h(b.spec, {}, {{"who", "ada"}});
  h.io.feed("nlu/event", {{"label", "no"}, {"user", "ada"}});
  h.io.feed("nlu/event", {{"label", "yes"}, {"user", "bob"}});
  CHECK(h.tick() == Status::running);
  CHECK(h.io.queued("nlu/event") == 0);
  h.io.feed("nlu/event", {{"label", "yes"}});  // user missing: no match
  h.io.feed("nlu/event", {{"label", "yes"}, {"user", "ada"}, {"extra", 1}});
  h.io.feed("nlu/event", {{"label", "yes"}, {"user", "ada"}});
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("m")["seq"] == 4);
  CHECK(h.io.queued("nlu/event") == 1);  // stops at the match, later ones stay queued
}

TEST_CASE("WaitMessage since = start ignores what queued before it started") {
  SpecBuilder b;
  b.node("main", "WaitMessage", {{"topic", "asr/text"}, {"since", "start"}, {"store", "m"}});
  Harness h(b.spec);
  h.io.feed("asr/text", {{"text", "old"}});
  CHECK(h.tick() == Status::running);
  CHECK(h.io.discarded == std::vector<std::string>{"asr/text"});
  h.io.feed("asr/text", {{"text", "new"}});
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("m")["body"]["text"] == "new");
  CHECK(h.io.discarded.size() == 1);  // only when starting, not on every tick
}

// A wait that starts at the next tick runs until `ms` have passed, then fails (ms = 0: runs on
// after ten thousand seconds).
static void check_wait_limit(Harness& h, long long ms) {
  CHECK(h.tick() == Status::running);
  if (ms == 0) {
    h.clock.advance(10'000'000);
    CHECK(h.tick() == Status::running);
    return;
  }
  h.clock.advance(ms - 1);
  CHECK(h.tick() == Status::running);
  h.clock.advance(1);
  CHECK(h.tick() == Status::failure);
}

TEST_CASE("WaitMessage timeout") {
  SpecBuilder b;
  b.node("main", "WaitMessage", {{"topic", "asr/text"}, {"timeout_ms", 50}});
  Harness h(b.spec);
  check_wait_limit(h, 50);

  SpecBuilder forever;
  forever.node("main", "WaitMessage", {{"topic", "asr/text"}});
  Harness hf(forever.spec);
  check_wait_limit(hf, 0);
}

// A session's answer timeout is the pipeline's (blackboard answer_timeout_ms, --set blackboard.KEY):
// read when the wait starts, so a value set between two waits counts for the second.
TEST_CASE("WaitMessage timeout from the blackboard") {
  SpecBuilder b;
  b.node("main", "WaitMessage", {{"topic", "coachee/end_of_turn"}, {"timeout_ms", "{answer_timeout_ms}"}});
  Harness h(b.spec, {}, {{"answer_timeout_ms", 30}});
  check_wait_limit(h, 30);
  h.tree->blackboard().set("answer_timeout_ms", 0);  // 0 waits forever, as a number in the file does
  check_wait_limit(h, 0);
}

TEST_CASE("WaitMessage with a blackboard timeout that is no duration is refused, naming the key and the value") {
  SpecBuilder b;
  b.node("main", "WaitMessage", {{"topic", "coachee/end_of_turn"}, {"timeout_ms", "{answer_timeout_ms}"}});
  // On the blackboard when the tree is built (the pipeline's, --set blackboard.KEY): the build fails.
  for (const json& bad : {json("soon"), json(-5), json(2.5)}) {
    INFO(bad.dump());
    CHECK_THROWS_WITH(Harness(b.spec, {}, {{"answer_timeout_ms", bad}}),
                      Catch::Contains("tree node 'main': timeout_ms \"{answer_timeout_ms}\" is " + bad.dump()));
  }
  // Missing then, or set later: the wait fails when it starts, with the same words in the log.
  Harness h(b.spec);
  CHECK(h.tick() == Status::failure);
  h.tree->blackboard().set("answer_timeout_ms", "later");
  CHECK(h.tick() == Status::failure);
  const auto lines = h.log_lines();
  REQUIRE(lines.size() == 2);
  CHECK_THAT(lines[0], Catch::Contains("tree node 'main': timeout_ms \"{answer_timeout_ms}\" is null"));
  CHECK_THAT(lines[1], Catch::Contains("is \"later\""));
}

TEST_CASE("CallService calls once, then succeeds with the reply") {
  SpecBuilder b;
  b.node("main", "CallService",
         {{"service", "policy/decide"},
          {"message", "features"},
          {"body", {{"x", "{n}"}}},
          {"deadline_ms", 200},
          {"store", "decision"}});
  Harness h(b.spec, {}, {{"n", 3}, {"decision_error", "old"}});
  CHECK(h.tick() == Status::running);
  REQUIRE(h.io.calls.size() == 1);
  const auto& call = h.io.last_call();
  CHECK(call.service == "policy/decide");
  CHECK(call.request.type == "features");
  CHECK(call.request.body == json{{"x", 3}});
  CHECK(call.deadline == std::chrono::milliseconds(200));
  h.clock.advance(30);
  CHECK(h.tick() == Status::running);
  CHECK(h.io.calls.size() == 1);

  h.clock.advance(12);
  h.io.answer("policy/decide", MemoryIO::ok({{"action", "summarise"}}));
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("decision") == json{{"action", "summarise"}});
  CHECK(h.bb("decision_ms").get<double>() == Approx(42.0));  // the tree's clock, advanced by hand
  CHECK_FALSE(h.tree->blackboard().has("decision_error"));
  CHECK_FALSE(h.io.last_call().cancelled);
}

TEST_CASE("CallService answered at once succeeds in the same tick") {
  SpecBuilder b;
  b.node("main", "CallService", {{"service", "policy/decide"}});
  Harness h(b.spec);
  h.io.auto_answers["policy/decide"] = MemoryIO::ok(json::object());
  CHECK(h.tick() == Status::success);
  CHECK(h.io.last_call().deadline == std::chrono::milliseconds(1000));
  CHECK(h.io.last_call().request.type == "record");
}

TEST_CASE("CallService fails on a timeout or remote error") {
  SECTION("error stored next to the reply key, and logged with the node and service") {
    SpecBuilder b;
    b.node("main", "CallService", {{"service", "policy/decide"}, {"store", "d"}});
    Harness h(b.spec);
    CHECK(h.tick() == Status::running);
    h.io.answer("policy/decide", MemoryIO::failed(CallResult::Status::timeout, "no reply in 1000 ms"));
    CHECK(h.tick() == Status::failure);
    CHECK(h.bb("d_error") == "timeout: no reply in 1000 ms");
    CHECK_FALSE(h.tree->blackboard().has("d"));
    REQUIRE(h.log_lines().size() == 1);
    CHECK_THAT(h.log_lines()[0], Catch::Contains("'main'") && Catch::Contains("policy/decide") &&
                                     Catch::Contains("timeout: no reply in 1000 ms"));
  }
  SECTION("without store the error is logged") {
    SpecBuilder b;
    b.node("main", "CallService", {{"service", "policy/decide"}});
    Harness h(b.spec);
    h.io.auto_answers["policy/decide"] = MemoryIO::failed(CallResult::Status::remote_error, "bad input");
    CHECK(h.tick() == Status::failure);
    REQUIRE(h.log_lines().size() == 1);
    CHECK_THAT(h.log_lines()[0], Catch::Contains("remote_error: bad input"));
  }
}

TEST_CASE("halting a running CallService cancels the call") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"ask"}).node("ask", "CallService", {{"service", "policy/decide"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  h.tree->halt();
  CHECK(h.io.last_call().cancelled);
  CHECK(h.tree->status() == Status::idle);
  CHECK(h.tick() == Status::running);
  CHECK(h.io.calls.size() == 2);  // a fresh call after the halt
}
