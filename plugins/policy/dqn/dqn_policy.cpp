// policy.dqn: the paper's GEN-RL (a frozen Q-network trained offline) and ADAPT-RL (the same
// network, copied per coachee and learning online after every turn, saved after every turn
// and reloaded at the coachee's next session).
#include <vita/vita.hpp>
#include <vita_dqn/agent.hpp>
#include <vita_dqn/model_file.hpp>

#include <vita_atomic_file/write.hpp>

#include <spdlog/spdlog.h>

#include <unistd.h>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <set>

namespace {

namespace fs = std::filesystem;
namespace dqn = vita::dqn;
namespace atomic_file = vita::atomic_file;
using nlohmann::json;

constexpr int kStateDim = 11;
constexpr int kPolicyActions = 3;
const char* const kActionNames[] = {"summarise", "follow_up", "new_episode", "repair"};

struct DecideRequest {
  std::string coachee;
  long long week = 0, turn = 0;
  Eigen::VectorXd state;
  std::optional<double> reward;
  int forced = -1;  // action index the session imposes
  bool end = false;
};

DecideRequest parse_request(const vita::Message& m) {
  const json f = vita::msg::Record::from_message(m).fields;
  auto bad = [](const std::string& what) { return std::invalid_argument("decide: " + what); };
  if (!f.is_object()) throw bad("the request must be a record");
  DecideRequest r;
  if (f.contains("coachee") && !f["coachee"].is_null()) {
    if (!f["coachee"].is_string()) throw bad("'coachee' must be a string, got " + f["coachee"].dump());
    r.coachee = f["coachee"].get<std::string>();
  }
  if (f.contains("week") && f["week"].is_number_integer()) r.week = f["week"].get<long long>();
  if (f.contains("turn") && f["turn"].is_number_integer()) r.turn = f["turn"].get<long long>();
  if (!f.contains("state") || !f["state"].is_array() || f["state"].size() != kStateDim)
    throw bad("'state' must be an array of " + std::to_string(kStateDim) + " numbers, got " +
              (f.contains("state") ? f["state"].dump() : std::string("no 'state' field in the record's fields")));
  r.state.resize(kStateDim);
  for (int i = 0; i < kStateDim; ++i) {
    const json& v = f["state"][static_cast<std::size_t>(i)];
    if (!v.is_number() || !std::isfinite(v.get<double>()))
      throw bad("'state[" + std::to_string(i) + "]' must be a finite number, got " + v.dump());
    r.state[i] = v.get<double>();
  }
  if (f.contains("reward") && !f["reward"].is_null()) {
    if (!f["reward"].is_number() || !std::isfinite(f["reward"].get<double>()))
      throw bad("'reward' must be a finite number or null, got " + f["reward"].dump());
    r.reward = f["reward"].get<double>();
  }
  if (f.contains("forced") && !f["forced"].is_null()) {
    const json& forced = f["forced"];
    for (int i = 0; i < 4; ++i)
      if (forced == kActionNames[i]) r.forced = i;
    if (r.forced < 0)
      throw bad("'forced' must be null or one of summarise, follow_up, new_episode, repair; got " + forced.dump());
  }
  if (f.contains("end") && !f["end"].is_null()) {
    if (!f["end"].is_boolean()) throw bad("'end' must be true or false, got " + f["end"].dump());
    r.end = f["end"].get<bool>();
  }
  return r;
}

vita::Message reply(int index, const Eigen::VectorXd& q, bool forced, const std::string& reason) {
  vita::msg::DialogueAction a;
  a.action = kActionNames[index];
  a.index = index;
  a.q_values.assign(q.data(), q.data() + q.size());
  a.forced = forced;
  a.reason = reason;
  return a.to_message();
}

// A stable hash (FNV-1a), so a coachee's exploration stream does not depend on the platform.
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

void check_shape(const dqn::Agent& a, const std::string& file) {
  if (a.state_dim() != kStateDim || a.actions() != kPolicyActions)
    throw dqn::ModelError("model file '" + file + "': has " + std::to_string(a.state_dim()) + " inputs and " +
                          std::to_string(a.actions()) + " outputs; the dialogue policy needs " +
                          std::to_string(kStateDim) + " and " + std::to_string(kPolicyActions));
}

// Model files this process has checked or written, by size and modification time. `vita
// simulate` configures a node for every session of a study, and reading every coachee's
// model again each time would double its cost; a file changed since (by size or time) is
// read again. Shared by the nodes of the process, which run on threads of their own.
class KnownModels {
 public:
  bool unchanged(const fs::path& file) {
    const auto stamp = stamp_of(file);
    const std::lock_guard lock(mutex_);
    const auto it = files_.find(file.string());
    return stamp && it != files_.end() && it->second == *stamp;
  }
  void remember(const fs::path& file) {
    const auto stamp = stamp_of(file);
    const std::lock_guard lock(mutex_);
    if (stamp) files_[file.string()] = *stamp;
  }

 private:
  using Stamp = std::pair<std::uintmax_t, fs::file_time_type>;
  static std::optional<Stamp> stamp_of(const fs::path& file) {
    std::error_code ec, ec2;
    Stamp s{fs::file_size(file, ec), fs::last_write_time(file, ec2)};
    if (ec || ec2) return std::nullopt;
    return s;
  }
  std::mutex mutex_;
  std::map<std::string, Stamp> files_;
};

KnownModels& known_models() {
  static KnownModels known;
  return known;
}

class DqnPolicy final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("policy.dqn", vita::Kind::policy,
                     "Q-network dialogue policy: frozen (GEN-RL) or learning online per coachee (ADAPT-RL)");
    c.version = "0.1.0";
    c.offer("decide", "record", "action",
            "{coachee, week, turn, state[11], reward|null, forced|null, end} -> the next dialogue action")
        .returning("action", std::vector<std::string>(std::begin(kActionNames), std::end(kActionNames)));
    c.param("mode", vita::ParamType::string,
            "frozen: greedy on `model`, no learning; adaptive: one learning model per coachee")
        .def("frozen")
        .one_of({"frozen", "adaptive"});
    c.param("algorithm", vita::ParamType::string, "Online learning rule (adaptive mode)")
        .def("dqn")
        .one_of({"dqn", "ddqn", "nfq"});
    c.param("model", vita::ParamType::path, "The generic model file (vita train-policy --out)");
    c.param("coachee_models", vita::ParamType::path,
            "Adaptive mode: directory of per-coachee models <coachee>.json and its index.json")
        .def("");
    c.param("create_models_dir", vita::ParamType::boolean,
            "Adaptive mode: create coachee_models when it is missing (otherwise a missing directory is an error)")
        .def(false);
    c.param("epsilon", vita::ParamType::number, "Adaptive mode: exploration probability (start of the schedule)")
        .def(0.3)
        .range(0, 1);
    c.param(
         "epsilon_schedule", vita::ParamType::string,
         "constant, linear (to epsilon_min over epsilon_decay decisions) or exponential (time constant epsilon_decay)")
        .def("constant")
        .one_of({"constant", "linear", "exponential"});
    c.param("epsilon_min", vita::ParamType::number, "Floor of a decaying epsilon").def(0.05).range(0, 1);
    c.param("epsilon_decay", vita::ParamType::integer, "Decisions of a coachee over which epsilon decays")
        .def(1000)
        .at_least(1);
    c.param("gamma", vita::ParamType::number, "Discount factor").def(0.9).range(0, 1);
    c.param("lr", vita::ParamType::number, "Adam learning rate (dqn, ddqn)").def(1e-3).range(1e-8, 1);
    c.param("batch", vita::ParamType::integer, "Minibatch size (dqn, ddqn)").def(32).range(1, 65536);
    c.param("replay_capacity", vita::ParamType::integer, "Transitions kept per coachee (oldest dropped)")
        .def(10000)
        .range(1, 10000000);
    c.param("updates_per_turn", vita::ParamType::integer,
            "Gradient steps (dqn, ddqn) or fitted Q iterations (nfq) after each rewarded turn")
        .def(4)
        .range(1, 100000);
    c.param("target_update", vita::ParamType::integer, "Copy the online network to the target every N gradient steps")
        .def(50)
        .at_least(1);
    c.param("target_tau", vita::ParamType::number, "If > 0: soft target update by this fraction every step instead")
        .def(0.0)
        .range(0, 1);
    c.param("huber_delta", vita::ParamType::number, "Huber loss threshold on the TD error").def(1.0).range(1e-6, 1e6);
    c.param("nfq_epochs", vita::ParamType::integer, "nfq: at most this many Rprop epochs per iteration")
        .def(200)
        .range(1, 100000);
    c.param("seed", vita::ParamType::integer, "Seeds each coachee's exploration at their first session").def(1);
    return c;
  }

  void configure(const vita::Params& p) override {
    adaptive_ = p.get<std::string>("mode") == "adaptive";
    config_.algorithm = *dqn::algorithm_from_string(p.get<std::string>("algorithm"));
    config_.gamma = p.get<double>("gamma");
    config_.lr = p.get<double>("lr");
    config_.batch = p.get<int>("batch");
    config_.replay_capacity = p.get<std::size_t>("replay_capacity");
    config_.target_update = p.get<int>("target_update");
    config_.target_tau = p.get<double>("target_tau");
    config_.huber_delta = p.get<double>("huber_delta");
    config_.nfq_epochs = p.get<int>("nfq_epochs");
    exploration_.epsilon = p.get<double>("epsilon");
    exploration_.schedule = *dqn::schedule_from_string(p.get<std::string>("epsilon_schedule"));
    exploration_.epsilon_min = p.get<double>("epsilon_min");
    exploration_.decay_decisions = p.get<double>("epsilon_decay");
    updates_per_turn_ = p.get<int>("updates_per_turn");
    seed_ = static_cast<std::uint64_t>(p.get<long long>("seed"));

    model_path_ = p.get<std::string>("model");
    if (model_path_.empty()) throw vita::ConfigError("model", "parameter 'model': a model file is required");
    try {
      // Kept as a document: each new coachee is built from it with a seed of their own.
      generic_doc_ = dqn::read_model_document(model_path_);
      auto loaded = dqn::model_from_json(generic_doc_, model_path_, config_, false, seed_);
      check_shape(loaded.agent, model_path_);
      generic_ = std::move(loaded.agent);
    } catch (const std::exception& e) {
      throw vita::ConfigError("model", e.what());
    }

    if (!adaptive_) return;
    const std::string dir = p.get<std::string>("coachee_models");
    if (dir.empty())
      throw vita::ConfigError("coachee_models",
                              "adaptive mode needs 'coachee_models', the directory of per-coachee models");
    dir_ = dir;
    std::error_code ec;
    if (p.get<bool>("create_models_dir") && !fs::exists(dir_, ec)) {
      fs::create_directories(dir_, ec);
      if (ec)
        throw vita::ConfigError("coachee_models",
                                "cannot create coachee_models directory '" + dir + "': " + ec.message());
    }
    if (!fs::is_directory(dir_, ec))
      throw vita::ConfigError("coachee_models", "coachee_models directory '" + dir + "' does not exist");
    if (::access(dir_.c_str(), W_OK) != 0)
      throw vita::ConfigError("coachee_models", "coachee_models directory '" + dir + "' is not writable");
    index_file_ = dir_ / "index.json";
    if (fs::exists(index_file_, ec)) {
      try {
        std::ifstream in(index_file_, std::ios::binary);
        const json idx = json::parse(in);
        if (!idx.is_object() || idx.value("format", "") != "vita-dqn-index")
          throw std::runtime_error("format is not \"vita-dqn-index\"");
        if (idx.value("version", 0) != 1)
          throw std::runtime_error("unknown version " + idx.value("version", json()).dump() + " (this build reads 1)");
        if (!idx.contains("coachees") || !idx["coachees"].is_object())
          throw std::runtime_error("'coachees' must be an object");
        for (const auto& [id, file] : idx["coachees"].items())
          if (!names_a_coachee(id))
            throw std::runtime_error("'coachees' lists " + json(id).dump() + ", which is not a coachee id");
          else if (file != id + ".json")
            throw std::runtime_error("'coachees." + id + "' must be \"" + id +
                                     ".json\", the coachee's model file; got " + file.dump());
        index_ = idx["coachees"];
      } catch (const std::exception& e) {
        throw vita::ConfigError("coachee_models", "index file '" + index_file_.string() + "': " + e.what());
      }
    }
    check_coachee_models();
  }

  void start(vita::Context& ctx) override {
    for (const auto& note : start_notes_) ctx.log().warn("{}", note);
    start_notes_.clear();
  }

  vita::Message on_request(vita::Context& ctx, std::string_view service, const vita::Message& request) override {
    if (service != "decide") throw std::invalid_argument("policy.dqn offers only 'decide'");
    DecideRequest req = parse_request(request);
    if (!adaptive_) {
      clip_state(ctx, generic_, req);
      const Eigen::VectorXd q = generic_.q_values(req.state);
      if (req.forced >= 0) return reply(req.forced, q, true, "forced");
      return reply(generic_.greedy(req.state), q, false, "greedy");
    }
    return decide_adaptive(ctx, req);
  }

 private:
  struct Session {
    dqn::Agent agent;
    json metadata;
    fs::path file;
    bool has_prev = false;
    Eigen::VectorXd prev_state;
    int prev_action = -1;
  };

  // Every model in the directory is read and checked now, before the session begins: a
  // corrupt, truncated or foreign file, or one the index lists that is gone, stops the
  // pipeline before the robot's first line instead of failing the coachee's first decision
  // four lines in. (The node does not know the coachee before that decision, so it checks
  // them all.) Temporary files that a killed write left behind are removed first.
  void check_coachee_models() {
    std::error_code ec;
    std::vector<fs::path> models;
    for (const auto& e : fs::directory_iterator(dir_, ec)) {
      if (remove_if_stale_temporary(e.path())) continue;
      if (e.path().extension() != ".json" || e.path() == index_file_) continue;
      if (names_a_coachee(e.path().stem().string())) models.push_back(e.path());
    }
    if (ec) throw vita::ConfigError("coachee_models", "cannot list '" + dir_.string() + "': " + ec.message());
    std::sort(models.begin(), models.end());
    for (const auto& file : models) {
      if (known_models().unchanged(file)) continue;
      try {
        auto loaded = dqn::load_model(file, config_, true, seed_);
        check_shape(loaded.agent, file.string());
      } catch (const std::exception& e) {
        throw vita::ConfigError("coachee_models", e.what());
      }
      known_models().remember(file);
    }
    for (const auto& [id, name] : index_.items())
      if (!fs::exists(dir_ / (id + ".json"), ec)) throw vita::ConfigError("coachee_models", missing_model(id));
  }

  std::string missing_model(const std::string& id) const {
    return "coachee '" + id + "': model file '" + (dir_ / (id + ".json")).string() + "' is missing although '" +
           index_file_.string() + "' lists it; not starting them afresh";
  }

  // `.<coachee>.json.tmp.<pid>.<n>` of a process that no longer runs: a save killed before its
  // rename (SIGKILL, SIGXFSZ, power loss). The model beside it is whole, old or new.
  bool remove_if_stale_temporary(const fs::path& file) {
    const std::string name = file.filename().string();
    const auto at = name.find(".json.tmp.");
    if (name.front() != '.' || at == std::string::npos) return false;
    const long pid = std::strtol(name.c_str() + at + 10, nullptr, 10);
    if (pid <= 0 || pid == ::getpid() || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) return false;
    std::error_code ec;
    if (!fs::remove(file, ec)) return false;
    start_notes_.push_back("removed '" + file.string() + "', left by an interrupted save of process " +
                           std::to_string(pid) + "; the model beside it is whole");
    return true;
  }

  static bool names_a_coachee(const std::string& id) {
    return !id.empty() && id.size() <= 128 && id.front() != '.' && id != "index" &&
           id.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.-") ==
               std::string::npos;
  }

  // The state as the model may see it: clipped to the ranges it was trained on, so that the
  // decision, the reply's Q-values and the transitions stored all use the same state. Each
  // entry clipped is logged once per session of a coachee (a new session starts with a
  // request without a reward), not once per turn.
  void clip_state(vita::Context& ctx, const dqn::Agent& agent, DecideRequest& req) {
    std::set<int>& warned = clip_warned_[req.coachee];
    if (!req.reward) warned.clear();
    for (const auto& c : agent.input_ranges().clip(req.state)) {
      if (!warned.insert(c.index).second) continue;
      const auto& r = agent.input_ranges();
      ctx.log().warn(
          "coachee {}, turn {}: state[{}] ({}) = {} is outside the range the model was trained on [{}, {}]; "
          "the policy uses {} (said once per session)",
          req.coachee, req.turn, c.index, dqn::dialogue_state_names()[static_cast<std::size_t>(c.index)], c.value,
          r.min[c.index], r.max[c.index], c.to);
    }
  }

  vita::Message decide_adaptive(vita::Context& ctx, DecideRequest& req) {
    auto it = sessions_.find(req.coachee);
    if (it == sessions_.end()) {
      it = sessions_.emplace(req.coachee, open_session(ctx, req)).first;
    } else if (!req.reward && it->second.has_prev) {
      // A first decision without an `end` before it: the previous session was cut short.
      it->second.has_prev = false;
      begin_session(it->second, req);
    }
    Session& s = it->second;
    dqn::Agent& agent = s.agent;
    clip_state(ctx, agent, req);

    if (req.reward && s.has_prev && s.prev_action < kPolicyActions) {
      // After a forced repair (index 3) there is no Q output to credit, so nothing is stored.
      agent.remember({s.prev_state, s.prev_action, *req.reward, req.state, req.end});
      const auto loss = agent.learn(updates_per_turn_);
      ctx.log().debug("coachee {}: learned from reward {:.3f} (TD huber {:.4f})", req.coachee, *req.reward, loss.huber);
    }
    if (req.end) {
      save(ctx, s, req);
      const Eigen::VectorXd q = agent.q_values(req.state);
      sessions_.erase(it);
      Eigen::Index best = 0;
      q.maxCoeff(&best);
      return reply(static_cast<int>(best), q, false, "greedy");
    }

    int index = 0;
    Eigen::VectorXd q;
    std::string reason;
    if (req.forced >= 0) {
      index = req.forced;
      q = agent.q_values(req.state);
      reason = "forced";
    } else {
      dqn::Choice c = agent.choose(req.state, exploration_);
      index = c.index;
      q = std::move(c.q);
      reason = c.explored ? "explore" : "greedy";
    }
    s.prev_state = req.state;
    s.prev_action = index;
    s.has_prev = true;
    s.metadata["turns"] = s.metadata.value("turns", 0) + 1;
    save(ctx, s, req);
    return reply(index, q, req.forced >= 0, reason);
  }

  Session open_session(vita::Context& ctx, const DecideRequest& req) {
    const std::string& id = req.coachee;
    if (id.empty()) throw std::invalid_argument("decide: adaptive mode needs the 'coachee' of the request");
    if (id == "index")
      throw std::invalid_argument("decide: coachee id 'index' is reserved (index.json lists the coachees)");
    if (!names_a_coachee(id))
      throw std::invalid_argument("decide: coachee id '" + id +
                                  "' cannot name a model file (letters, digits, '_', '-', '.'; not starting with '.')");
    Session s;
    s.file = dir_ / (id + ".json");
    std::error_code ec;
    if (fs::exists(s.file, ec)) {
      auto loaded = dqn::load_model(s.file, config_, true, seed_);
      check_shape(loaded.agent, s.file.string());
      s.agent = std::move(loaded.agent);
      s.metadata = std::move(loaded.metadata);
      ctx.log().info("coachee {}: continuing from {} ({} decisions so far)", id, s.file.string(), s.agent.decisions());
    } else if (index_.contains(id)) {
      throw std::runtime_error(missing_model(id));
    } else {
      auto fresh = dqn::model_from_json(generic_doc_, model_path_, config_, false, seed_ ^ fnv1a(id));
      s.agent = std::move(fresh.agent);
      s.metadata = {
          {"coachee", id}, {"started_from", model_path_}, {"created", vita::dqn::utc_timestamp()}, {"sessions", 0}};
      ctx.log().info("coachee {}: first session, starting from the generic model {}", id, model_path_);
    }
    begin_session(s, req);
    return s;
  }

  static void begin_session(Session& s, const DecideRequest& req) {
    s.metadata["coachee"] = req.coachee;
    s.metadata["sessions"] = s.metadata.value("sessions", 0) + 1;
    s.metadata["week"] = req.week;
    s.metadata["turns"] = 0;
  }

  void save(vita::Context& ctx, Session& s, const DecideRequest& req) {
    s.metadata["updated"] = vita::dqn::utc_timestamp();
    s.metadata["turn"] = req.turn;
    s.metadata["algorithm"] = dqn::to_string(config_.algorithm);
    dqn::save_model(s.file, s.agent, s.metadata);
    known_models().remember(s.file);
    if (!index_.contains(req.coachee)) {
      json coachees = index_;
      coachees[req.coachee] = s.file.filename().string();
      const json idx = {{"format", "vita-dqn-index"}, {"version", 1}, {"coachees", coachees}};
      atomic_file::write_file(index_file_, idx.dump(2) + "\n");
      index_ = std::move(coachees);  // only once it is on disk, so a failed write is retried
      ctx.log().debug("coachee {} added to {}", req.coachee, index_file_.string());
    }
  }

  bool adaptive_ = false;
  dqn::AgentConfig config_;
  dqn::Exploration exploration_;
  int updates_per_turn_ = 4;
  std::uint64_t seed_ = 1;
  std::string model_path_;
  dqn::Agent generic_;
  json generic_doc_;
  fs::path dir_, index_file_;
  json index_ = json::object();
  std::map<std::string, Session> sessions_;
  std::map<std::string, std::set<int>> clip_warned_;  // per coachee: state entries already reported
  std::vector<std::string> start_notes_;              // found at configure, logged at start
};

}  // namespace

VITA_PLUGIN(DqnPolicy)
