#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;

namespace {
const json inc = {{"key", "n"}, {"op", "add"}, {"value", 1}};
}

TEST_CASE("Sequence resumes at its running child and restarts after finishing") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"inc", "hear", "say"})
      .node("inc", "SetBlackboard", inc)
      .node("hear", "WaitMessage", {{"topic", "asr/text"}})
      .node("say", "Publish", {{"topic", "say"}});
  Harness h(b.spec);

  CHECK(h.tick() == Status::running);
  CHECK(h.tick() == Status::running);
  CHECK(h.bb("n") == 1);  // not re-run while a later child is running
  CHECK(h.io.published.empty());

  h.io.feed("asr/text", {{"text", "hello"}});
  CHECK(h.tick() == Status::success);
  CHECK(h.io.published.size() == 1);
  CHECK(h.status_of("inc") == Status::idle);  // children reset for the next run
  CHECK(h.status_of("say") == Status::idle);

  CHECK(h.tick() == Status::running);
  CHECK(h.bb("n") == 2);
}

TEST_CASE("Sequence fails at the first failing child and starts over next time") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"inc", "no", "say"})
      .node("inc", "SetBlackboard", inc)
      .node("no", "AlwaysFailure")
      .node("say", "Publish", {{"topic", "say"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::failure);
  CHECK(h.io.published.empty());
  CHECK(h.status_of("inc") == Status::idle);
  CHECK(h.tick() == Status::failure);
  CHECK(h.bb("n") == 2);
}

TEST_CASE("Fallback tries children until one succeeds, resuming a running one") {
  SpecBuilder b;
  b.node("main", "Fallback", {}, {"first", "hear", "say"})
      .node("first", "Sequence", {}, {"inc", "no"})
      .node("inc", "SetBlackboard", inc)
      .node("no", "AlwaysFailure")
      .node("hear", "WaitMessage", {{"topic", "asr/text"}})
      .node("say", "Publish", {{"topic", "say"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  CHECK(h.tick() == Status::running);
  CHECK(h.bb("n") == 1);
  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);
  CHECK(h.io.published.empty());  // never reached: an earlier child succeeded

  SECTION("fails when every child fails") {
    SpecBuilder f;
    f.node("main", "Fallback", {}, {"a", "b"}).node("a", "AlwaysFailure").node("b", "AlwaysFailure");
    Harness hf(f.spec);
    CHECK(hf.tick() == Status::failure);
    CHECK(hf.changed("b", Status::idle, Status::failure));
  }
}

TEST_CASE("Parallel with default thresholds needs every child") {
  SpecBuilder b;
  b.node("main", "Parallel", {}, {"pause", "hear"})
      .node("pause", "Wait", {{"ms", 10}})
      .node("hear", "WaitMessage", {{"topic", "asr/text"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  h.clock.advance(10);
  CHECK(h.tick() == Status::running);
  CHECK(h.status_of("pause") == Status::success);
  h.clock.advance(1000);
  CHECK(h.tick() == Status::running);  // the finished Wait is not ticked (and restarted) again
  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);
  int pause_successes = 0;
  for (const auto& c : h.changes)
    if (c.id == "pause" && c.to == Status::success) ++pause_successes;
  CHECK(pause_successes == 1);
}

TEST_CASE("Parallel that succeeds halts the still-running siblings and cancels their calls") {
  SpecBuilder b;
  b.node("main", "Parallel", {{"success_threshold", 1}}, {"hear", "ask"})
      .node("hear", "WaitMessage", {{"topic", "asr/text"}})
      .node("ask", "CallService", {{"service", "policy/decide"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  REQUIRE(h.io.calls.size() == 1);
  CHECK_FALSE(h.io.last_call().cancelled);

  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);
  CHECK(h.io.last_call().cancelled);
  CHECK(h.changed("ask", Status::running, Status::idle));
}

TEST_CASE("Parallel fails at the failure threshold or when success is out of reach") {
  SECTION("failure threshold 1 (default) halts the rest") {
    SpecBuilder b;
    b.node("main", "Parallel", {}, {"hear", "no"})
        .node("hear", "WaitMessage", {{"topic", "asr/text"}})
        .node("no", "AlwaysFailure");
    Harness h(b.spec);
    CHECK(h.tick() == Status::failure);
    CHECK(h.changed("hear", Status::running, Status::idle));
  }
  SECTION("success unreachable") {
    SpecBuilder b;
    b.node("main", "Parallel", {{"success_threshold", 2}, {"failure_threshold", 3}}, {"x", "y", "hear"})
        .node("x", "AlwaysFailure")
        .node("y", "AlwaysFailure")
        .node("hear", "WaitMessage", {{"topic", "asr/text"}});
    Harness h(b.spec);
    CHECK(h.tick() == Status::failure);
  }
  SECTION("still reachable keeps running") {
    SpecBuilder b;
    b.node("main", "Parallel", {{"success_threshold", 2}, {"failure_threshold", 2}}, {"x", "hear", "hear2"})
        .node("x", "AlwaysFailure")
        .node("hear", "WaitMessage", {{"topic", "asr/text"}})
        .node("hear2", "WaitMessage", {{"topic", "cam/face"}});
    Harness h(b.spec);
    CHECK(h.tick() == Status::running);
    h.io.feed("asr/text", json::object());
    CHECK(h.tick() == Status::running);
    h.io.feed("cam/face", json::object());
    CHECK(h.tick() == Status::success);
  }
}

TEST_CASE("status changes are reported child first, with the tick number") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"a", "b"}).node("a", "AlwaysSuccess").node("b", "AlwaysSuccess");
  Harness h(b.spec);
  h.tick();
  using S = Status;
  const std::vector<Change> first = {
      {"a", S::idle, S::success, 1}, {"b", S::idle, S::success, 1}, {"main", S::idle, S::success, 1},
      {"a", S::success, S::idle, 1}, {"b", S::success, S::idle, 1},
  };
  CHECK(h.changes == first);
  CHECK(h.types.at("main") == "Sequence");
  CHECK(h.types.at("a") == "AlwaysSuccess");

  h.changes.clear();
  h.tick();
  REQUIRE(h.changes.size() == 6);
  CHECK(h.changes[0] == Change{"main", S::success, S::idle, 2});
  CHECK(h.changes[3] == Change{"main", S::idle, S::success, 2});
  CHECK(h.tree->ticks() == 2);
}

TEST_CASE("halting the tree halts running children first and reports it") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"hear"}).node("hear", "WaitMessage", {{"topic", "asr/text"}});
  Harness h(b.spec);
  h.tick();
  using S = Status;
  CHECK(h.changes == std::vector<Change>{{"hear", S::idle, S::running, 1}, {"main", S::idle, S::running, 1}});
  h.changes.clear();
  h.tree->halt();
  CHECK(h.changes == std::vector<Change>{{"hear", S::running, S::idle, 1}, {"main", S::running, S::idle, 1}});
  CHECK(h.tree->status() == Status::idle);
  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);  // can be ticked again
}

TEST_CASE("a named node used twice gets an instance per use") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"step", "step"}).node("step", "SetBlackboard", inc);
  Harness h(b.spec);
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("n") == 2);
}

TEST_CASE("the initial blackboard and subscriptions are available") {
  SpecBuilder b;
  b.node("main", "Parallel", {}, {"h1", "h2", "h3"})
      .node("h1", "WaitMessage", {{"topic", "asr/text"}})
      .node("h2", "WaitMessage", {{"topic", "cam/face"}})
      .node("h3", "WaitMessage", {{"topic", "asr/text"}})
      .node("other", "WaitMessage", {{"topic", "not/built"}});
  Harness h(b.spec, {}, {{"week", 3}});
  CHECK(h.bb("week") == 3);
  CHECK(h.tree->subscriptions() == std::vector<std::string>{"asr/text", "cam/face"});
}

TEST_CASE("a throwing status callback does not disturb the tree") {
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"inc", "hear"})
      .node("inc", "SetBlackboard", inc)
      .node("hear", "WaitMessage", {{"topic", "asr/text"}});
  Harness h(b.spec);
  h.tree->on_status_change([](const core::bt::StatusChange&) { throw std::runtime_error("bus down"); });
  CHECK(h.tick() == Status::running);
  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("n") == 1);
  CHECK_THAT(h.log_lines().at(0), Catch::Contains("bus down"));
}
