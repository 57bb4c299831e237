#include "tree_support.hpp"

using namespace vita;
using namespace vita::test;

namespace {

// Counts down one step per tick from `from`, writing what is left to the blackboard.
class Countdown : public TreeLeaf {
 public:
  explicit Countdown(const Params& p) : from_(p.get<int>("from")), key_(p.get<std::string>("key")) {}
  Status tick(LeafContext& ctx) override {
    if (left_ < 0) left_ = from_;
    ctx.blackboard().set(key_, left_);
    ctx.blackboard().set("seen_time", ctx.now().time_since_epoch().count());
    if (left_ == 0) {
      left_ = -1;
      return Status::success;
    }
    --left_;
    return Status::running;
  }
  void halt(LeafContext& ctx) override {
    ctx.blackboard().set("halted", true);
    left_ = -1;
  }

 private:
  int from_;
  std::string key_;
  int left_ = -1;
};

class Broken : public TreeLeaf {
 public:
  Status tick(LeafContext&) override { throw std::runtime_error("sensor unplugged"); }
};

LeafType countdown_type() {
  LeafType t;
  t.name = "Countdown";
  t.summary = "counts down";
  ParamSpec from;
  from.name = "from";
  from.type = ParamType::integer;
  from.def(2);
  ParamSpec key;
  key.name = "key";
  key.type = ParamType::string;
  t.params = {from, key};
  t.create = [](const Params& p) -> std::unique_ptr<TreeLeaf> { return std::make_unique<Countdown>(p); };
  return t;
}

}  // namespace

TEST_CASE("a plugin leaf type gets checked params with defaults and ticks through the tree") {
  const LeafType countdown = countdown_type();
  const core::bt::LeafRegistry leaves{{"Countdown", &countdown}};
  SpecBuilder b;
  b.node("main", "Sequence", {}, {"count", "done"})
      .node("count", "Countdown", {{"key", "left"}})
      .node("done", "Publish", {{"topic", "done"}});
  Harness h(b.spec, leaves);
  CHECK(h.tick() == Status::running);
  CHECK(h.bb("left") == 2);  // the default of `from`
  CHECK(h.tick() == Status::running);
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("left") == 0);
  CHECK(h.io.published.size() == 1);
  CHECK(h.types.at("count") == "Countdown");
}

TEST_CASE("a plugin leaf is halted through TreeLeaf::halt and reads the tree's clock") {
  const LeafType countdown = countdown_type();
  const core::bt::LeafRegistry leaves{{"Countdown", &countdown}};
  SpecBuilder b;
  b.node("main", "Timeout", {{"ms", 30}}, {"count"}).node("count", "Countdown", {{"from", 100}, {"key", "left"}});
  Harness h(b.spec, leaves);
  CHECK(h.tick() == Status::running);
  const json t0 = h.bb("seen_time");
  h.clock.advance(10);
  CHECK(h.tick() == Status::running);
  CHECK(h.bb("seen_time").get<long long>() - t0.get<long long>() ==
        std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::milliseconds(10)).count());
  CHECK_FALSE(h.tree->blackboard().has("halted"));
  h.clock.advance(20);
  CHECK(h.tick() == Status::failure);
  CHECK(h.bb("halted") == true);
}

TEST_CASE("a plugin leaf's bad arguments are refused and its exceptions fail the node") {
  const LeafType countdown = countdown_type();
  LeafType broken;
  broken.name = "Broken";
  broken.create = [](const Params&) -> std::unique_ptr<TreeLeaf> { return std::make_unique<Broken>(); };
  const core::bt::LeafRegistry leaves{{"Countdown", &countdown}, {"Broken", &broken}};

  SpecBuilder bad;
  bad.node("main", "Countdown", {{"from", "ten"}, {"key", "k"}});
  const auto ds = core::bt::check_tree(bad.spec, leaves, nullptr);
  REQUIRE(ds.size() == 1);
  CHECK(ds[0].key == "tree.nodes.main.from");

  SpecBuilder b;
  b.node("main", "Fallback", {}, {"x", "ok"}).node("x", "Broken").node("ok", "AlwaysSuccess");
  Harness h(b.spec, leaves);
  CHECK(h.tick() == Status::success);
  CHECK(h.changed("x", Status::idle, Status::failure));
  REQUIRE_FALSE(h.log_lines().empty());
  CHECK_THAT(h.log_lines()[0], Catch::Contains("sensor unplugged"));
}

TEST_CASE("a plugin leaf is created with its library's data dir") {
  LeafType probe;
  probe.name = "DataDir";
  // A leaf that writes what it was given, so the tree's blackboard shows it.
  struct WritesDataDir : TreeLeaf {
    explicit WritesDataDir(const Params& p) : dir(p.data_dir().string()) {}
    Status tick(LeafContext& ctx) override {
      ctx.blackboard().set("data_dir", dir);
      return Status::success;
    }
    std::string dir;
  };
  probe.create = [](const Params& p) -> std::unique_ptr<TreeLeaf> { return std::make_unique<WritesDataDir>(p); };
  const core::bt::LeafRegistry leaves{{"DataDir", core::bt::PluginLeafType(&probe, "/opt/lab/share/vita/lab.leaves")}};
  SpecBuilder b;
  b.node("main", "DataDir");
  Harness h(b.spec, leaves);
  CHECK(h.tick() == Status::success);
  CHECK(h.bb("data_dir") == "/opt/lab/share/vita/lab.leaves");
}
