// `vita simulate`: whole studies with simulated coachees, headless and as fast as the CPU
// allows. Every session is the real pipeline (the session tree, the policy, language and
// safety plugins) with sensor.simulated_coachee in place of the person; this command only
// composes the pipeline, runs it once per coachee and week, and sums up the records.
#include "common.hpp"

#include <vita/core/runtime.hpp>
#include <vita/core/signals.hpp>
#include <vita/session_record.hpp>

#include <toml++/toml.h>
#include <nlohmann/json.hpp>
#include <vita_toml_read/read.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

namespace vita::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace vita::core;

const char* kSimulateHelp = R"(vita simulate --study FILE --policy NAME [options]

Runs a study with simulated coachees: for each week, one whole session per coachee through
the real session pipeline, with sensor.simulated_coachee answering as the coachee's persona
would. Prints the mean reward per week (and per persona) and writes the session records.

The study file names what is simulated (configs/studies/default.toml):
  [study.policies]    NAME = policy file, one per configuration (prescripted, generic, ...)
  [study.simulation]  session = the session pipeline without a policy
                      personas = the personas file; coachee_personas = ids given to
                      S01, S02, ... in turn

Options:
  --policy NAME        which of study.policies to use (required)
  --coachees N         simulated coachees, S01..SNN (default 17)
  --weeks N            weeks to run, from week 1 (default: all of the study's)
  --seed N             seeds every coachee's answers and the policy (default 1); the same
                       seed gives the same study
  --persona ID         give every coachee this persona instead of coachee_personas
  --out DIR            where records/, models/, pipeline.toml and summary.json go; must be
                       new or empty (default simulations/<study>-<policy>-seed<N>)
  --jobs N             sessions run at once (default: the number of CPUs); coachees of one
                       week run in parallel, weeks in order
  --set KEY=VALUE      passed to every session, as for vita run
  --quiet              only the summary table

A session whose pipeline dropped input messages (a queue overflowed) is named in a warning,
on stderr and in summary.json's "warnings": its data would depend on the host's speed.

A node that does not stop within stop_deadline_ms is abandoned and named; its session did not
complete, and the others go on.

Exit codes: 0 every session completed, 1 a bad study or pipeline, or a session that did not
complete (it is named), 2 usage, 128+N signal N (SIGINT 130, SIGTERM 143, SIGHUP 129): the
sessions running stop cleanly, no more start, and the summary holds those that ran.
)";

struct SimulationStudy {
  fs::path file;
  std::string name;
  int weeks = 0;
  std::map<std::string, fs::path> policies;
  fs::path session;
  fs::path personas;
  std::vector<std::string> coachee_personas;
};

std::string at_line(const fs::path& file, const toml::node* n) {
  return toml_read::where(file.string(), n ? static_cast<int>(n->source().begin.line) : 0);
}

SimulationStudy read_study(const fs::path& file) {
  SimulationStudy s;
  s.file = fs::absolute(file).lexically_normal();
  const toml::table t = toml_read::parse_file(s.file, "study file");  // its Error says file:line:column
  const fs::path dir = s.file.parent_path();
  const toml::table* study = t["study"].as_table();
  if (!study) throw std::runtime_error(s.file.string() + ": missing [study] table");
  s.name = study->get_as<std::string>("name") ? study->get_as<std::string>("name")->get() : s.file.stem().string();
  const toml::array* weeks = study->get_as<toml::array>("weeks");
  if (!weeks || weeks->empty()) throw std::runtime_error(at_line(s.file, study) + ": study.weeks: expected a list");
  s.weeks = static_cast<int>(weeks->size());

  auto path_of = [&](const toml::node& n, const std::string& key) {
    const auto* v = n.as_string();
    if (!v || v->get().empty()) throw std::runtime_error(at_line(s.file, &n) + ": " + key + ": expected a file path");
    const fs::path p = (dir / v->get()).lexically_normal();
    if (!fs::is_regular_file(p))
      throw std::runtime_error(at_line(s.file, &n) + ": " + key + ": " + p.string() + " does not exist");
    return p;
  };
  const toml::table* policies = study->get_as<toml::table>("policies");
  if (!policies || policies->empty())
    throw std::runtime_error(at_line(s.file, study) + ": study.policies: expected a table of policy files by name");
  for (const auto& [k, v] : *policies)
    s.policies[std::string(k.str())] = path_of(v, "study.policies." + std::string(k.str()));

  const toml::table* sim = study->get_as<toml::table>("simulation");
  if (!sim) throw std::runtime_error(at_line(s.file, study) + ": missing [study.simulation] table");
  for (const char* key : {"session", "personas", "coachee_personas"})
    if (!sim->get(key)) throw std::runtime_error(at_line(s.file, sim) + ": study.simulation." + key + ": missing");
  s.session = path_of(*sim->get("session"), "study.simulation.session");
  s.personas = path_of(*sim->get("personas"), "study.simulation.personas");
  const toml::array* ids = sim->get("coachee_personas")->as_array();
  if (!ids || ids->empty())
    throw std::runtime_error(at_line(s.file, sim->get("coachee_personas")) +
                             ": study.simulation.coachee_personas: expected a list of persona ids");
  for (const auto& id : *ids) {
    if (!id.is_string())
      throw std::runtime_error(at_line(s.file, &id) + ": study.simulation.coachee_personas: expected strings");
    s.coachee_personas.push_back(id.as_string()->get());
  }
  return s;
}

// splitmix64: independent, reproducible seeds per coachee and week from the study's seed.
std::int64_t derive_seed(std::int64_t seed, int coachee, int week, int stream) {
  std::uint64_t z = static_cast<std::uint64_t>(seed) * 0x9E3779B97F4A7C15ULL +
                    static_cast<std::uint64_t>(coachee) * 1000003ULL + static_cast<std::uint64_t>(week) * 7919ULL +
                    static_cast<std::uint64_t>(stream) * 104729ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return static_cast<std::int64_t>(z >> 1);  // non-negative, fits a TOML integer
}

struct Stats {
  std::size_t n = 0;
  double mean = 0, sd = 0;
};

Stats stats_of(const std::vector<double>& v) {
  Stats s;
  s.n = v.size();
  if (v.empty()) return s;
  double sum = 0;
  for (double x : v) sum += x;
  s.mean = sum / static_cast<double>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.sd = v.size() > 1 ? std::sqrt(ss / static_cast<double>(v.size() - 1)) : 0.0;
  return s;
}

struct SessionResult {
  std::string coachee, persona;
  int week = 0;
  bool completed = false;
  std::string problem;
  fs::path record_dir;
  std::vector<double> rewards;
  std::map<std::string, int> actions;
  // Messages an input queue dropped ("node.port"): the session's data then depends on how
  // fast the host ran, which a simulation must not; each is a warning in the summary.
  std::map<std::string, std::uint64_t> dropped;
  double seconds = 0;
};

// The record directory a session wrote (there is one per coachee and week in a fresh --out).
fs::path find_record(const fs::path& records, const std::string& coachee, int week) {
  const std::string prefix = "week" + std::to_string(week) + "-";
  for (const auto& record : find_session_records({records / coachee}))
    if (record.filename().string().rfind(prefix, 0) == 0) return record;
  return {};
}

// A simulated session's record must be whole: a torn last line is a problem of the session.
void read_turns(const fs::path& record, SessionResult& r) {
  const auto turns = vita::record::read_json_lines(record / "turns.jsonl");  // ReadError names file and line
  if (!turns.torn.empty()) throw std::runtime_error(turns.torn);
  for (const auto& line : turns.lines) {
    const json& turn = line.value;
    if (!turn.is_object()) continue;
    if (turn.contains("reward") && turn["reward"].is_number()) r.rewards.push_back(turn["reward"].get<double>());
    if (turn.contains("action") && turn["action"].is_object())
      ++r.actions[turn["action"].value("action", std::string("?"))];
  }
}

int cmd_simulate(const Args& args) {
  std::string study_file, policy, out, only_persona;
  long long coachees = 17, weeks = 0, seed = 1, jobs = 0;
  bool quiet = false;
  std::vector<std::string> user_overrides;
  auto number = [&](std::size_t& i, long long& dst, long long lo) {
    long long x = 0;
    if (i + 1 >= args.size() || !parse_int(args[++i], x) || x < lo) return false;
    dst = x;
    return true;
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--study" || a == "--policy" || a == "--out" || a == "--persona" || a == "--set") {
      if (i + 1 >= args.size()) return usage_error(a + " needs a value", kSimulateHelp);
      const std::string& v = args[++i];
      if (a == "--study") study_file = v;
      else if (a == "--policy") policy = v;
      else if (a == "--out") out = v;
      else if (a == "--persona") only_persona = v;
      else user_overrides.push_back(v);
    } else if (a == "--coachees" || a == "--weeks" || a == "--jobs") {
      long long& dst = a == "--coachees" ? coachees : a == "--weeks" ? weeks : jobs;
      if (!number(i, dst, 1)) return usage_error(a + " takes a whole number >= 1", kSimulateHelp);
    } else if (a == "--seed") {
      if (!number(i, seed, 0)) return usage_error("--seed takes a whole number >= 0", kSimulateHelp);
    } else if (a == "--quiet") {
      quiet = true;
    } else {
      return usage_error("unknown argument " + a, kSimulateHelp);
    }
  }
  if (study_file.empty()) return usage_error("vita simulate needs --study FILE", kSimulateHelp);
  if (policy.empty()) return usage_error("vita simulate needs --policy NAME", kSimulateHelp);
  if (coachees > 999) return usage_error("--coachees is at most 999", kSimulateHelp);

  SimulationStudy study;
  try {
    study = read_study(study_file);
  } catch (const std::exception& e) {
    std::cerr << "vita: " << e.what() << "\n";
    return kInvalid;
  }
  if (!study.policies.count(policy)) {
    std::string known;
    for (const auto& [name, file] : study.policies) known += (known.empty() ? "" : ", ") + name;
    std::cerr << "vita: " << study.file.string() << ": no policy \"" << policy << "\" in study.policies (it has "
              << known << ")\n";
    return kInvalid;
  }
  if (weeks == 0) weeks = study.weeks;
  if (weeks > study.weeks) {
    std::cerr << "vita: --weeks " << weeks << ": the study has " << study.weeks << " weeks\n";
    return kInvalid;
  }
  if (jobs == 0) jobs = std::max(1u, std::thread::hardware_concurrency());

  const fs::path out_dir =
      fs::absolute(out.empty() ? fs::path("simulations") /
                                     (study.file.stem().string() + "-" + policy + "-seed" + std::to_string(seed))
                               : fs::path(out))
          .lexically_normal();
  std::error_code ec;
  if (fs::exists(out_dir, ec) && !(fs::is_directory(out_dir, ec) && fs::is_empty(out_dir, ec))) {
    // Adaptive models in an old --out would carry over into this study.
    std::cerr << "vita: " << out_dir.string() << " is not empty; give a new or empty --out\n";
    return kInvalid;
  }
  const fs::path records = out_dir / "records", models = out_dir / "models";
  fs::create_directories(records);
  fs::create_directories(models);
  const fs::path pipeline = out_dir / "pipeline.toml";
  {
    std::ofstream p(pipeline);
    p << "# Written by vita simulate: the study's simulated session with its policy \"" << policy << "\".\n"
      << "include = [" << toml_string(study.session.string()) << ", " << toml_string(study.policies[policy].string())
      << "]\n"
      << "[pipeline]\nrecords = \"records\"\nmodels = \"models\"\n";
  }

  // Which plugin parameters exist decides what each session gets (only adaptive policies
  // keep per-coachee models, only some policies take a seed).
  Checked base = check(pipeline, user_overrides);
  if (!base.ok()) {
    print_errors(base.all_errors());
    std::cerr << "vita: the simulated session of " << study.file.string() << " is invalid; nothing was run\n";
    return kInvalid;
  }
  if (const int code = interrupted_so_far(); code >= 0) return code;
  auto has_param = [&](const std::string& node, const std::string& param) {
    auto it = base.validated.nodes.find(node);
    return it != base.validated.nodes.end() && it->second.params.has(param);
  };
  for (const char* node : {"session", "coachee", "policy"})
    if (!base.validated.nodes.count(node)) {
      std::cerr << "vita: " << study.session.string() << " has no node \"" << node
                << "\" (a simulated session needs session, coachee and policy)\n";
      return kInvalid;
    }

  std::vector<std::string> persona_of(static_cast<std::size_t>(coachees));
  std::vector<std::string> ids(static_cast<std::size_t>(coachees));
  for (int c = 0; c < coachees; ++c) {
    char id[16];
    std::snprintf(id, sizeof id, "S%02d", c + 1);
    ids[static_cast<std::size_t>(c)] = id;
    persona_of[static_cast<std::size_t>(c)] =
        only_persona.empty() ? study.coachee_personas[static_cast<std::size_t>(c) % study.coachee_personas.size()]
                             : only_persona;
  }

  auto overrides_for = [&](int c, int week) {
    std::vector<std::string> o = {
        "blackboard.coachee=" + toml_string(ids[static_cast<std::size_t>(c)]),
        "blackboard.week=" + std::to_string(week),
        "session.study=" + toml_string(study.file.string()),
        // The pipeline's records and models are --out's (pipeline.toml); these two hold even
        // where a lab's session or policy file names directories of its own, so that no
        // simulation reads or mixes with another's.
        "session.records=" + toml_string(records.string()),
        "session.clock=\"inputs\"",
        "coachee.personas=" + toml_string(study.personas.string()),
        "coachee.persona=" + toml_string(persona_of[static_cast<std::size_t>(c)]),
        "coachee.study=" + toml_string(study.file.string()),
        "coachee.week=" + std::to_string(week),
        "coachee.seed=" + std::to_string(derive_seed(seed, c, week, 1)),
    };
    if (has_param("policy", "coachee_models")) o.push_back("policy.coachee_models=" + toml_string(models.string()));
    if (has_param("policy", "seed")) o.push_back("policy.seed=" + std::to_string(derive_seed(seed, c, week, 2)));
    for (const auto& u : user_overrides) o.push_back(u);
    return o;
  };

  auto run_session = [&](int c, int week) {
    SessionResult r;
    r.coachee = ids[static_cast<std::size_t>(c)];
    r.persona = persona_of[static_cast<std::size_t>(c)];
    r.week = week;
    const auto t0 = std::chrono::steady_clock::now();
    Checked checked = check(pipeline, overrides_for(c, week));
    if (!checked.ok()) {
      std::ostringstream os;
      for (const auto& d : checked.all_errors()) os << d.str() << "\n";
      r.problem = "invalid: " + os.str();
      return r;
    }
    try {
      const int stop_deadline_ms = checked.loaded.spec.stop_deadline_ms;
      RuntimeOptions options;
      options.handle_signals = true;  // a stop signal ends every session running, and the study
      Runtime runtime(std::move(checked.loaded.spec), std::move(checked.validated), options);
      runtime.start();
      const RunOutcome outcome = runtime.wait();
      std::string failed_nodes;
      for (const auto& state : runtime.node_states())
        if (state.failed)
          failed_nodes += (failed_nodes.empty() ? "" : "; ") + ("node '" + state.id + "': " + state.error);
      for (const auto& in : runtime.input_stats())
        if (in.dropped > 0) r.dropped[in.node + "." + in.port] += in.dropped;
      if (runtime.abandoned_threads())
        // This process runs on (other sessions): the abandoned thread keeps what it uses.
        r.problem = describe_abandoned(runtime.abandoned_nodes(), stop_deadline_ms);
      else if (outcome != RunOutcome::tree_success || !failed_nodes.empty())
        r.problem = std::string(to_string(outcome)) +
                    (runtime.stop_reason().empty() ? "" : ": " + runtime.stop_reason()) +
                    (failed_nodes.empty() ? "" : " (" + failed_nodes + ")");
    } catch (const std::exception& e) {
      r.problem = std::string("could not run: ") + e.what();
    }
    r.record_dir = find_record(records, r.coachee, week);
    if (r.record_dir.empty()) {
      if (r.problem.empty()) r.problem = "no session record was written";
    } else {
      try {
        read_turns(r.record_dir, r);
      } catch (const std::exception& e) {
        if (r.problem.empty()) r.problem = e.what();
      }
    }
    r.completed = r.problem.empty();
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  };

  if (!quiet)
    std::cout << "vita simulate: " << study.name << ", policy " << policy << ", " << coachees << " coachees x " << weeks
              << " weeks, seed " << seed << ", " << jobs << " at once\n"
              << std::flush;
  const auto started = std::chrono::steady_clock::now();
  std::vector<SessionResult> results;
  std::vector<std::string> warnings;
  std::mutex mutex;
  bool failed = false;
  for (int week = 1; week <= weeks && !failed; ++week) {
    std::atomic<int> next{0};
    std::vector<SessionResult> this_week(static_cast<std::size_t>(coachees));
    auto worker = [&] {
      for (int c = next++; c < coachees && !take_stop_signal(); c = next++) {
        this_week[static_cast<std::size_t>(c)] = run_session(c, week);
        const auto& r = this_week[static_cast<std::size_t>(c)];
        std::lock_guard lock(mutex);
        if (!quiet) {
          const Stats s = stats_of(r.rewards);
          std::printf("  week %d %s (%s): %s, %zu rewards, mean %.2f, %.2f s\n", week, r.coachee.c_str(),
                      r.persona.c_str(), r.completed ? "completed" : "FAILED", s.n, s.mean, r.seconds);
          std::fflush(stdout);
        }
      }
    };
    std::vector<std::thread> threads;
    for (long long j = 0; j < std::min(jobs, coachees); ++j) threads.emplace_back(worker);
    for (auto& t : threads) t.join();
    if (take_stop_signal()) {
      // Sessions never begun are not failures; the summary holds those that ran.
      std::erase_if(this_week, [](const SessionResult& r) { return r.coachee.empty(); });
      failed = true;
    }
    for (auto& r : this_week) {
      for (const auto& [input, n] : r.dropped) {
        warnings.push_back("simulated session " + r.coachee + " week " + std::to_string(r.week) + ": input " + input +
                           " dropped " + std::to_string(n) + " messages, so its record depends on the host's speed");
        std::cerr << "vita: warning: " << warnings.back() << "\n";
      }
      if (!r.completed) {
        std::cerr << "vita: simulated session " << r.coachee << " week " << r.week << " did not complete: " << r.problem
                  << (r.record_dir.empty() ? "" : " (record " + r.record_dir.string() + ")") << "\n";
        failed = true;
      }
      results.push_back(std::move(r));
    }
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();

  // The summary: mean reward per week, overall and per persona.
  std::vector<std::string> personas;
  for (const auto& p : persona_of)
    if (std::find(personas.begin(), personas.end(), p) == personas.end()) personas.push_back(p);
  json summary = {
      {"study", study.name},     {"study_file", study.file.string()},
      {"policy", policy},        {"seed", seed},
      {"coachees", coachees},    {"weeks", weeks},
      {"out", out_dir.string()}, {"elapsed_s", elapsed},
      {"warnings", warnings},    {"sessions_per_s", elapsed > 0 ? static_cast<double>(results.size()) / elapsed : 0.0}};
  for (std::size_t c = 0; c < ids.size(); ++c) summary["personas"][ids[c]] = persona_of[c];
  std::printf("\n%-11s %4s %8s %8s %8s %7s", "policy", "week", "sessions", "rewards", "mean", "sd");
  for (const auto& p : personas) std::printf(" %12.12s", p.c_str());
  std::printf("\n");
  for (int week = 1; week <= weeks; ++week) {
    std::vector<double> all;
    std::map<std::string, std::vector<double>> by_persona;
    std::map<std::string, int> actions;
    int sessions = 0;
    for (const auto& r : results) {
      if (r.week != week) continue;
      ++sessions;
      all.insert(all.end(), r.rewards.begin(), r.rewards.end());
      auto& v = by_persona[r.persona];
      v.insert(v.end(), r.rewards.begin(), r.rewards.end());
      for (const auto& [a, n] : r.actions) actions[a] += n;
    }
    if (sessions == 0) continue;
    const Stats s = stats_of(all);
    json w = {{"week", week},   {"sessions", sessions}, {"rewards", s.n},
              {"mean", s.mean}, {"sd", s.sd},           {"actions", actions}};
    std::printf("%-11s %4d %8d %8zu %8.2f %7.2f", policy.c_str(), week, sessions, s.n, s.mean, s.sd);
    for (const auto& p : personas) {
      const Stats ps = stats_of(by_persona[p]);
      w["by_persona"][p] = {{"rewards", ps.n}, {"mean", ps.mean}, {"sd", ps.sd}};
      std::printf(" %12.2f", ps.mean);
    }
    std::printf("\n");
    summary["per_week"].push_back(w);
  }
  for (const auto& r : results) {
    const Stats s = stats_of(r.rewards);
    summary["sessions"].push_back({{"coachee", r.coachee},
                                   {"persona", r.persona},
                                   {"week", r.week},
                                   {"completed", r.completed},
                                   {"problem", r.problem},
                                   {"rewards", r.rewards},
                                   {"mean_reward", s.mean},
                                   {"actions", r.actions},
                                   {"dropped_messages", r.dropped},
                                   {"record_dir", r.record_dir.string()},
                                   {"seconds", r.seconds}});
  }
  {
    const fs::path tmp = out_dir / "summary.json.tmp";
    std::ofstream f(tmp);
    f << summary.dump(2) << "\n";
    f.close();
    fs::rename(tmp, out_dir / "summary.json");
  }
  std::printf("\n%zu sessions in %.1f s (%.1f sessions/s); records in %s, summary in %s\n", results.size(), elapsed,
              elapsed > 0 ? static_cast<double>(results.size()) / elapsed : 0.0, records.string().c_str(),
              (out_dir / "summary.json").string().c_str());
  std::fflush(stdout);
  if (const int sig = take_stop_signal()) {
    std::cerr << "vita: simulate: stopped by " << signal_name(sig) << "; the summary holds the sessions that ran\n";
    return 128 + sig;
  }
  return failed ? kInvalid : kOk;
}

const CommandRegistration registration(
    {"simulate", "vita simulate --study FILE --policy NAME [--coachees N] [--weeks N] [--seed N] [--out DIR]",
     kSimulateHelp, &cmd_simulate, true});

}  // namespace
}  // namespace vita::cli
