#include <vita_dqn/model_file.hpp>

#include <vita_atomic_file/write.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>

namespace vita::dqn {

namespace fs = std::filesystem;
using nlohmann::json;

const std::vector<std::string>& dialogue_action_names() {
  static const std::vector<std::string> names = {"summarise", "follow_up", "new_episode"};
  return names;
}

namespace {

json vector_json(const Eigen::Ref<const Eigen::VectorXd>& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json layers_json(const Mlp& net) {
  json layers = json::array();
  for (std::size_t l = 0; l < net.layers(); ++l) {
    const auto w = net.weights(l);
    json rows = json::array();
    for (Eigen::Index i = 0; i < w.rows(); ++i) rows.push_back(vector_json(w.row(i).transpose()));
    layers.push_back({{"W", std::move(rows)}, {"b", vector_json(net.bias(l))}});
  }
  return layers;
}

// Reading with the place of a problem in the message.
struct Reader {
  const std::string& source;

  [[noreturn]] void fail(const std::string& what) const { throw ModelError("model file '" + source + "': " + what); }
  const json& field(const json& obj, const std::string& key, const std::string& where) const {
    if (!obj.is_object() || !obj.contains(key)) fail("missing '" + where + key + "'");
    return obj.at(key);
  }
  double number(const json& v, const std::string& where) const {
    if (!v.is_number()) fail("'" + where + "' must be a number, got " + v.dump());
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail("'" + where + "' is not finite");
    return d;
  }
  std::int64_t integer(const json& v, const std::string& where) const {
    if (!v.is_number_integer()) fail("'" + where + "' must be an integer, got " + v.dump());
    return v.get<std::int64_t>();
  }
  void numbers(const json& v, Eigen::Index n, const std::string& where, double* out) const {
    if (!v.is_array() || static_cast<Eigen::Index>(v.size()) != n)
      fail("'" + where + "' must be an array of " + std::to_string(n) + " numbers");
    for (Eigen::Index i = 0; i < n; ++i)
      out[i] = number(v[static_cast<std::size_t>(i)], where + "[" + std::to_string(i) + "]");
  }
  Eigen::VectorXd vector(const json& v, Eigen::Index n, const std::string& where) const {
    Eigen::VectorXd out(n);
    numbers(v, n, where, out.data());
    return out;
  }
  void layers(const json& v, Mlp& net, const std::string& where) const {
    if (!v.is_array() || v.size() != net.layers())
      fail("'" + where + "' must hold " + std::to_string(net.layers()) + " layers");
    for (std::size_t l = 0; l < net.layers(); ++l) {
      const std::string at = where + "[" + std::to_string(l) + "]";
      const json& W = field(v[l], "W", at + ".");
      auto w = net.weights(l);
      if (!W.is_array() || static_cast<Eigen::Index>(W.size()) != w.rows())
        fail("'" + at + ".W' must have " + std::to_string(w.rows()) + " rows");
      for (Eigen::Index i = 0; i < w.rows(); ++i) {
        const Eigen::VectorXd row =
            vector(W[static_cast<std::size_t>(i)], w.cols(), at + ".W[" + std::to_string(i) + "]");
        w.row(i) = row.transpose();
      }
      net.bias(l) = vector(field(v[l], "b", at + "."), w.rows(), at + ".b");
    }
  }
};

}  // namespace

json model_to_json(const Agent& agent, const json& metadata) {
  const Mlp& net = agent.online();
  json doc;
  doc["format"] = kFormatName;
  doc["version"] = kFormatVersion;
  doc["state_dim"] = net.inputs();
  json actions = json::array();
  for (int a = 0; a < net.outputs(); ++a)
    actions.push_back(a < static_cast<int>(dialogue_action_names().size())
                          ? dialogue_action_names()[static_cast<std::size_t>(a)]
                          : "action_" + std::to_string(a));
  doc["actions"] = actions;
  doc["layers"] = net.sizes();
  doc["activation"] = "relu";
  doc["algorithm"] = to_string(agent.config().algorithm);
  const auto& c = agent.config();
  doc["hyperparameters"] = {{"gamma", c.gamma},
                            {"lr", c.lr},
                            {"batch", c.batch},
                            {"replay_capacity", c.replay_capacity},
                            {"target_update", c.target_update},
                            {"target_tau", c.target_tau},
                            {"huber_delta", c.huber_delta},
                            {"nfq_epochs", c.nfq_epochs}};
  if (!agent.input_ranges().empty())
    doc["input_ranges"] = {{"min", vector_json(agent.input_ranges().min)},
                           {"max", vector_json(agent.input_ranges().max)}};
  doc["weights"] = layers_json(net);
  doc["target_weights"] = layers_json(agent.target());
  const Adam& adam = agent.adam();
  doc["optimizer"] = {{"type", "adam"},  {"lr", adam.lr}, {"beta1", adam.beta1},      {"beta2", adam.beta2},
                      {"eps", adam.eps}, {"t", adam.t},   {"m", vector_json(adam.m)}, {"v", vector_json(adam.v)}};
  json transitions = json::array();
  const ReplayBuffer& replay = agent.replay();
  for (std::size_t i = 0; i < replay.size(); ++i) {
    const Transition& t = replay.at(i);
    transitions.push_back({{"s", vector_json(t.state)},
                           {"a", t.action},
                           {"r", t.reward},
                           {"s2", vector_json(t.next_state)},
                           {"done", t.done}});
  }
  doc["replay"] = {{"capacity", replay.capacity()}, {"transitions", std::move(transitions)}};
  doc["decisions"] = agent.decisions();
  doc["updates"] = agent.updates();
  std::ostringstream rng;
  rng << agent.rng();
  doc["rng"] = rng.str();
  doc["metadata"] = metadata.is_object() ? metadata : json::object();
  return doc;
}

LoadedModel model_from_json(const json& doc, const std::string& source, const AgentConfig& config, bool training_state,
                            std::uint64_t seed) {
  const Reader rd{source};
  if (!doc.is_object()) rd.fail("not a JSON object");
  const json& format = rd.field(doc, "format", "");
  if (format != kFormatName) rd.fail("format is " + format.dump() + ", expected \"" + kFormatName + "\"");
  const json& version = rd.field(doc, "version", "");
  if (!version.is_number_integer() || version.get<long long>() != kFormatVersion)
    rd.fail("unknown format version " + version.dump() + " (this build reads version " +
            std::to_string(kFormatVersion) + ")");
  const json& layers = rd.field(doc, "layers", "");
  if (!layers.is_array() || layers.size() < 2) rd.fail("'layers' must list at least input and output sizes");
  std::vector<int> sizes;
  for (std::size_t i = 0; i < layers.size(); ++i) {
    const auto n = rd.integer(layers[i], "layers[" + std::to_string(i) + "]");
    if (n < 1 || n > 100000)
      rd.fail("'layers[" + std::to_string(i) + "]' = " + std::to_string(n) + " is not a layer size");
    sizes.push_back(static_cast<int>(n));
  }
  const auto state_dim = rd.integer(rd.field(doc, "state_dim", ""), "state_dim");
  if (state_dim != sizes.front())
    rd.fail("'state_dim' " + std::to_string(state_dim) + " differs from the input layer " +
            std::to_string(sizes.front()));
  const json& actions = rd.field(doc, "actions", "");
  if (!actions.is_array() || static_cast<int>(actions.size()) != sizes.back())
    rd.fail("'actions' must name the " + std::to_string(sizes.back()) + " outputs");
  if (doc.contains("activation") && doc["activation"] != "relu")
    rd.fail("activation " + doc["activation"].dump() + " is not supported (relu)");

  LoadedModel out;
  AgentConfig fresh_config = config;
  out.agent = Agent(fresh_config, sizes, seed);
  Agent& agent = out.agent;
  if (doc.contains("input_ranges")) {
    const json& r = doc["input_ranges"];
    if (!r.is_object()) rd.fail("'input_ranges' must be an object {\"min\": [...], \"max\": [...]}");
    InputRanges ranges;
    ranges.min = rd.vector(rd.field(r, "min", "input_ranges."), sizes.front(), "input_ranges.min");
    ranges.max = rd.vector(rd.field(r, "max", "input_ranges."), sizes.front(), "input_ranges.max");
    for (Eigen::Index i = 0; i < ranges.size(); ++i)
      if (ranges.min[i] > ranges.max[i])
        rd.fail("'input_ranges.max[" + std::to_string(i) + "]' (" + json(ranges.max[i]).dump() +
                ") is below 'input_ranges.min[" + std::to_string(i) + "]' (" + json(ranges.min[i]).dump() + ")");
    agent.set_input_ranges(std::move(ranges));
  } else if (sizes.front() == dialogue_state_bounds().size()) {
    // Written before models carried their ranges: the dialogue state's own bounds.
    agent.set_input_ranges(dialogue_state_bounds());
  }
  rd.layers(rd.field(doc, "weights", ""), agent.online(), "weights");
  if (doc.contains("target_weights")) rd.layers(doc["target_weights"], agent.target(), "target_weights");
  else agent.target() = agent.online();
  out.metadata = doc.contains("metadata") && doc["metadata"].is_object() ? doc["metadata"] : json::object();
  if (!training_state) {
    agent.target() = agent.online();
    return out;
  }

  const Eigen::Index n = agent.online().parameter_count();
  if (doc.contains("optimizer") && !doc["optimizer"].is_null()) {
    const json& opt = doc["optimizer"];
    if (rd.field(opt, "type", "optimizer.") != "adam") rd.fail("'optimizer.type' must be \"adam\"");
    Adam& adam = agent.adam();
    adam.beta1 = rd.number(rd.field(opt, "beta1", "optimizer."), "optimizer.beta1");
    adam.beta2 = rd.number(rd.field(opt, "beta2", "optimizer."), "optimizer.beta2");
    adam.eps = rd.number(rd.field(opt, "eps", "optimizer."), "optimizer.eps");
    adam.t = rd.integer(rd.field(opt, "t", "optimizer."), "optimizer.t");
    adam.m = rd.vector(rd.field(opt, "m", "optimizer."), n, "optimizer.m");
    adam.v = rd.vector(rd.field(opt, "v", "optimizer."), n, "optimizer.v");
    adam.lr = config.lr;
  }
  if (doc.contains("replay")) {
    const json& replay = doc["replay"];
    const json& list = rd.field(replay, "transitions", "replay.");
    if (!list.is_array()) rd.fail("'replay.transitions' must be an array");
    const int dim = sizes.front();
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string at = "replay.transitions[" + std::to_string(i) + "]";
      Transition t;
      t.state = rd.vector(rd.field(list[i], "s", at + "."), dim, at + ".s");
      t.action = static_cast<int>(rd.integer(rd.field(list[i], "a", at + "."), at + ".a"));
      if (t.action < 0 || t.action >= sizes.back()) rd.fail("'" + at + ".a' is out of range");
      t.reward = rd.number(rd.field(list[i], "r", at + "."), at + ".r");
      t.next_state = rd.vector(rd.field(list[i], "s2", at + "."), dim, at + ".s2");
      const json& done = rd.field(list[i], "done", at + ".");
      if (!done.is_boolean()) rd.fail("'" + at + ".done' must be true or false");
      t.done = done.get<bool>();
      // Clipped like a new transition: a buffer saved before models had ranges may hold a
      // state far outside them, which would go on feeding every minibatch.
      agent.remember(std::move(t));
    }
  }
  if (doc.contains("decisions")) agent.set_decisions(rd.integer(doc["decisions"], "decisions"));
  if (doc.contains("updates")) agent.set_updates(rd.integer(doc["updates"], "updates"));
  if (doc.contains("rng")) {
    if (!doc["rng"].is_string()) rd.fail("'rng' must be a string");
    std::istringstream in(doc["rng"].get<std::string>());
    in >> agent.rng();
    if (in.fail()) rd.fail("'rng' is not a saved random generator state");
  }
  return out;
}

json read_model_document(const fs::path& file) {
  std::error_code ec;
  if (!fs::exists(file, ec)) throw ModelError("model file '" + file.string() + "' does not exist");
  if (fs::is_directory(file, ec)) throw ModelError("model file '" + file.string() + "' is a directory");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw ModelError("model file '" + file.string() + "' cannot be read: " + std::strerror(errno));
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw ModelError("model file '" + file.string() + "' is not valid JSON (corrupt or truncated?): " + e.what());
  }
  return doc;
}

LoadedModel load_model(const fs::path& file, const AgentConfig& config, bool training_state, std::uint64_t seed) {
  return model_from_json(read_model_document(file), file.string(), config, training_state, seed);
}

void save_model(const fs::path& file, const Agent& agent, const json& metadata) {
  atomic_file::write_file(file, model_to_json(agent, metadata).dump());
}

std::string utc_timestamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace vita::dqn
