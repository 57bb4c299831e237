#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;

namespace {
const json inc = {{"key", "n"}, {"op", "add"}, {"value", 1}};
}

TEST_CASE("Repeat runs its child to success count times, one run per tick") {
  SpecBuilder b;
  b.node("main", "Repeat", {{"count", 3}}, {"inc"}).node("inc", "SetBlackboard", inc);
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  CHECK(h.bb("n") == 1);
  CHECK(h.tick() == Status::running);
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("n") == 3);
  CHECK(h.tick() == Status::running);  // a new run counts from zero again
  CHECK(h.bb("n") == 4);
}

TEST_CASE("Repeat fails when its child fails") {
  SpecBuilder b;
  b.node("main", "Repeat", {{"count", 5}}, {"body"})
      .node("body", "Sequence", {}, {"inc", "small"})
      .node("inc", "SetBlackboard", inc)
      .node("small", "Condition", {{"key", "n"}, {"op", "<"}, {"value", 2}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  CHECK(h.tick() == Status::failure);
  CHECK(h.bb("n") == 2);
}

TEST_CASE("Retry gives a failing child up to count attempts") {
  SpecBuilder b;
  b.node("main", "Retry", {{"count", 3}}, {"body"})
      .node("body", "Sequence", {}, {"inc", "enough"})
      .node("inc", "SetBlackboard", inc)
      .node("enough", "Condition", {{"key", "n"}, {"op", ">="}, {"value", "{need}"}});

  SECTION("succeeds at the third attempt") {
    Harness h(b.spec, {}, {{"need", 3}});
    CHECK(h.tick() == Status::running);
    CHECK(h.tick() == Status::running);
    CHECK(h.tick() == Status::success);
    CHECK(h.bb("n") == 3);
  }
  SECTION("fails after the last attempt") {
    Harness h(b.spec, {}, {{"need", 4}});
    CHECK(h.tick() == Status::running);
    CHECK(h.tick() == Status::running);
    CHECK(h.tick() == Status::failure);
    CHECK(h.bb("n") == 3);
  }
  SECTION("a first success needs no retry") {
    Harness h(b.spec, {}, {{"need", 1}});
    CHECK(h.tick() == Status::success);
  }
}

TEST_CASE("Timeout fails and halts a child that is still running") {
  SpecBuilder b;
  b.node("main", "Timeout", {{"ms", 100}}, {"hear"}).node("hear", "WaitMessage", {{"topic", "asr/text"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  h.clock.advance(99);
  CHECK(h.tick() == Status::running);
  h.clock.advance(1);
  const int takes_before = h.io.takes;
  CHECK(h.tick() == Status::failure);
  CHECK(h.io.takes == takes_before);  // the expired wait got no further tick
  CHECK(h.changed("hear", Status::running, Status::idle));

  // The next run has its own time limit.
  CHECK(h.tick() == Status::running);
  h.clock.advance(50);
  h.io.feed("asr/text", json::object());
  CHECK(h.tick() == Status::success);
}

TEST_CASE("Timeout over a CallService cancels the call") {
  SpecBuilder b;
  b.node("main", "Timeout", {{"ms", 50}}, {"ask"}).node("ask", "CallService", {{"service", "policy/decide"}});
  Harness h(b.spec);
  CHECK(h.tick() == Status::running);
  h.clock.advance(50);
  CHECK(h.tick() == Status::failure);
  CHECK(h.io.last_call().cancelled);
}

TEST_CASE("Inverter, ForceSuccess and ForceFailure") {
  auto run = [](const std::string& decorator, const std::string& leaf) {
    SpecBuilder b;
    b.node("main", decorator, {}, {"x"})
        .node("x", leaf, leaf == "WaitMessage" ? json{{"topic", "a/b"}} : json::object());
    Harness h(b.spec);
    return h.tick();
  };
  CHECK(run("Inverter", "AlwaysSuccess") == Status::failure);
  CHECK(run("Inverter", "AlwaysFailure") == Status::success);
  CHECK(run("Inverter", "WaitMessage") == Status::running);
  CHECK(run("ForceSuccess", "AlwaysFailure") == Status::success);
  CHECK(run("ForceSuccess", "AlwaysSuccess") == Status::success);
  CHECK(run("ForceSuccess", "WaitMessage") == Status::running);
  CHECK(run("ForceFailure", "AlwaysSuccess") == Status::failure);
  CHECK(run("ForceFailure", "AlwaysFailure") == Status::failure);
  CHECK(run("ForceFailure", "WaitMessage") == Status::running);
}
