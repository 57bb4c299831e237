// A well-formed plugin with a node and two behaviour-tree leaf types, used to check that a
// good library loads, that its contract and leaves are visible, and that its objects work.
#include <vita/messages.hpp>
#include <vita/plugin.hpp>

#include <memory>
#include <vector>

namespace {

class Forward : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.leaves", vita::Kind::utility, "forwards records and adds tree leaves");
    c.optional_input("in", "record", "records to forward");
    c.output("out", "record", "the same records, with 'gain' added");
    c.param("gain", vita::ParamType::number, "added to every record").def(1.0).range(0.0, 10.0);
    return c;
  }
  void configure(const vita::Params& params) override { gain_ = params.get<double>("gain"); }
  void on_message(vita::Context& ctx, const vita::Input& input) override {
    auto r = vita::msg::Record::from_message(input.message);
    r.fields["gain"] = gain_;
    ctx.publish("out", r.to_message());
  }

 private:
  double gain_ = 1.0;
};

// Succeeds on the `ticks`-th tick; a halt starts the count again.
class CountTicks : public vita::TreeLeaf {
 public:
  explicit CountTicks(const vita::Params& params) : target_(params.get<int>("ticks")) {}
  vita::Status tick(vita::LeafContext& ctx) override {
    ++count_;
    ctx.blackboard().set("count_ticks", count_);
    return count_ >= target_ ? vita::Status::success : vita::Status::running;
  }
  void halt(vita::LeafContext&) override { count_ = 0; }

 private:
  int target_;
  int count_ = 0;
};

// Writes one blackboard entry and succeeds at once.
class SetKey : public vita::TreeLeaf {
 public:
  explicit SetKey(const vita::Params& params) : key_(params.get<std::string>("key")), value_(params.at("value")) {}
  vita::Status tick(vita::LeafContext& ctx) override {
    ctx.blackboard().set(key_, value_);
    return vita::Status::success;
  }

 private:
  std::string key_;
  nlohmann::json value_;
};

const std::vector<vita::LeafType>& leaf_types() {
  static const std::vector<vita::LeafType> types = [] {
    std::vector<vita::LeafType> t(2);
    t[0].name = "CountTicks";
    t[0].summary = "running until it has been ticked `ticks` times, then success";
    t[0].params.push_back({});
    t[0].params.back().name = "ticks";
    t[0].params.back().type = vita::ParamType::integer;
    t[0].params.back().def(3).at_least(1);
    t[0].create = [](const vita::Params& p) -> std::unique_ptr<vita::TreeLeaf> {
      return std::make_unique<CountTicks>(p);
    };
    t[1].name = "SetKey";
    t[1].summary = "sets blackboard[key] = value, then success";
    t[1].params.push_back({});
    t[1].params.back().name = "key";
    t[1].params.back().type = vita::ParamType::string;
    t[1].params.push_back({});
    t[1].params.back().name = "value";
    t[1].params.back().type = vita::ParamType::table;
    t[1].params.back().def(nlohmann::json::object());
    t[1].create = [](const vita::Params& p) -> std::unique_ptr<vita::TreeLeaf> { return std::make_unique<SetKey>(p); };
    return t;
  }();
  return types;
}

}  // namespace

VITA_PLUGIN(Forward, leaf_types)
