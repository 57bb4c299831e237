// vita_bench: latency of the bus against raw ZeroMQ, behaviour-tree tick lateness under
// load, cold start, face expression inference, facial action features, the per-turn cost of the policy (policy.dqn
// decide), of line generation (language.template) and of the safety screen on a pasted megabyte (moderation.local), and
// the real-time factors of the audio stages (VAD, resampler, flite), the rupture models' inference per window. Prints
// tables and writes every figure to a JSON file.
//
//   vita_bench [--quick] [--out FILE] [--only
//   bus,tree,cold,face,vision,kernels,action,policy,language,moderation,audio,tts,stt,turn,ros,robots,seqnn] [--plugins
//   DIR]
#include "bench.hpp"
#include "node_bench.hpp"

#include <vita/message.hpp>
#include <vita_audio/echo_canceller.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <set>
#include <sstream>
#include <string>

#include <sys/utsname.h>
#include <unistd.h>

namespace {

using nlohmann::json;
using namespace vita_bench;

void usage(std::FILE* to) {
  std::fprintf(to,
               "usage: vita_bench [--quick] [--out FILE] [--only LIST] [--transports LIST] [--plugins DIR]\n"
               "  --quick        short run (smoke test; figures are not meaningful)\n"
               "  --out FILE     where to write the JSON results (default bench.json)\n"
               "  --only LIST    comma-separated subset of: "
               "bus,tree,cold,face,vision,kernels,action,policy,language,moderation,audio,tts,stt,turn,ros,robots "
               "(default all)\n"
               "  --transports LIST  bus benchmark on a subset of: inproc,ipc,tcp (default all)\n"
               "  --bus-samples N    bus benchmark: 64 B samples per mode and round (default 350)\n"
               "  --bus-rounds N     bus benchmark: rounds per case (default 60)\n"
               "  --plugins DIR  directory of the bench.* plugins (default: the build's)\n");
}

std::string read_first(const std::string& file, const std::string& key) {
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key, 0) != 0) continue;
    auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    auto value = line.substr(colon + 1);
    value.erase(0, value.find_first_not_of(" \t"));
    return value;
  }
  return "unknown";
}

std::string utc_now() {
  std::time_t t = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

json load_average() {
  double l[3] = {0, 0, 0};
  if (getloadavg(l, 3) != 3) return nullptr;
  return json::array({l[0], l[1], l[2]});
}

json machine_info() {
  utsname u{};
  uname(&u);
  return {{"nproc", online_cpus()},
          {"cpu_model", read_first("/proc/cpuinfo", "model name")},
          {"kernel", std::string(u.sysname) + " " + u.release},
          {"hostname", u.nodename},
          {"date", utc_now()},
          {"load_average_start", load_average()}};
}

std::string fmt_fixed(double v, int decimals) {
  char text[32];
  std::snprintf(text, sizeof text, "%.*f", decimals, v);
  return text;
}

json goal(const std::string& name, const std::string& target, double measured, bool met) {
  return {{"goal", name}, {"target", target}, {"measured", std::round(measured * 1000.0) / 1000.0}, {"met", met}};
}

json evaluate_goals(const json& results) {
  json goals = json::array();
  if (results.contains("bus")) {
    for (const auto& c : results["bus"]) {
      const auto bytes = c["payload_bytes"].get<long long>();
      const std::string label =
          "bus/raw " + std::string(c["cpus"] == "one" ? "1cpu " : "") + c["transport"].get<std::string>() + " " +
          (bytes >= (1 << 20) ? std::to_string(bytes >> 20) + " MiB" : std::to_string(bytes) + " B");
      for (const char* q : {"p50", "p99"}) {
        const std::string key = std::string("ratio_bus_raw_") + q;
        const double x = c[key].get<double>();
        json g = goal(label + " " + q, "<= 1.15x", x, x <= 1.15);
        if (c.contains(key + "_interval95")) g["interval95"] = c[key + "_interval95"];
        goals.push_back(std::move(g));
      }
    }
  }
  if (results.contains("tree")) {
    for (const auto& t : results["tree"]) {
      if (t["load_threads"].get<int>() == 0) continue;  // the unloaded baseline has no goal
      const double p99 = t["p99_us"].get<double>();
      goals.push_back(goal("tree tick lateness p99 at " + std::to_string(t["tick_hz"].get<int>()) + " Hz (us)",
                           "< 1000 us", p99, p99 < 1000.0));
    }
  }
  if (results.contains("cold_start")) {
    const double median = results["cold_start"]["summary"]["first_message_ms"]["median"].get<double>();
    goals.push_back(goal("cold start to first message, median (ms)", "< 300 ms", median, median < 300.0));
  }
  if (results.contains("face_expression")) {
    // A third of the 66.7 ms frame budget of the whole face chain at 15 fps on one core.
    const double p99 = results["face_expression"]["per_crop_wall"]["p99_us"].get<double>() / 1000.0;
    goals.push_back(goal("face expression per crop p99 (ms)", "< 22 ms", p99, p99 < 22.0));
  }
  if (results.contains("face_chain")) {
    // Issue 5: the whole chain at 15 fps or better on one core at 640x480, with detector.face's
    // default detector (issue 14: the tiny face detector).
    const double fps = results["face_chain"]["tiny_whole_chain_fps_wall"].get<double>();
    goals.push_back(goal("face chain at 640x480 with the default detector (tiny_face), frames/s (mean wall time)",
                         ">= 15", fps, fps >= 15.0));
  }
  if (results.contains("audio_dsp")) {
    for (const auto& v : results["audio_dsp"]["vad"]) {
      const double rtf = v["rtf_cpu"].get<double>();
      goals.push_back(goal("vad real-time factor, " + std::to_string(v["frame_ms"].get<int>()) + " ms frames", "< 0.02",
                           rtf, rtf < 0.02));
    }
    if (results["audio_dsp"].contains("speech_features")) {
      for (const auto& v : results["audio_dsp"]["speech_features"]) {
        const double rtf = v["rtf_cpu"].get<double>();
        goals.push_back(goal("speech features real-time factor, " + std::to_string(v["in_rate"].get<int>()) + " Hz in",
                             "< 0.02", rtf, rtf < 0.02));
      }
    }
    // The echo canceller at its default filter within a tenth of each 20 ms chunk.
    if (results["audio_dsp"].contains("echo_canceller")) {
      const double default_ms = vita::audio::EchoCancellerOptions{}.filter_ms;
      for (const auto& v : results["audio_dsp"]["echo_canceller"]) {
        if (v.at("filter_ms").get<double>() != default_ms) continue;
        const double p99 = v.at("cpu_us_per_chunk").at("p99_us").get<double>() / 1000.0;
        const bool suppress = v.value("suppress", false);
        goals.push_back(goal(std::string("echo canceller per 20 ms chunk p99 (ms), ") +
                                 std::to_string(static_cast<int>(default_ms)) + " ms filter (the default)" +
                                 (suppress ? " and suppressor" : ""),
                             "< 2", p99, p99 < 2.0));
      }
    }
  }
  if (results.contains("tts")) {
    for (const auto& v : results["tts"]) {
      const double rtf = v["rtf_wall"]["p50"].get<double>();
      goals.push_back(
          goal("tts_flite " + v["voice"].get<std::string>() + " real-time factor, median", "< 1", rtf, rtf < 1.0));
    }
  }
  if (results.contains("stt")) {
    const double rtf = results["stt"]["rtf_cpu"].get<double>();
    goals.push_back(goal("stt_pocketsphinx real-time factor on one core (CPU)", "< 1", rtf, rtf < 1.0));
  }
  if (results.contains("turn_latency")) {
    const auto& t = results["turn_latency"];
    auto p = [](const nlohmann::json& stats, const char* key) {
      return stats.is_object() && stats.contains(key) ? stats[key].get<double>() : 1e9;
    };
    const double beyond = p(t["offline"]["stages"].value("beyond_threshold_ms", nlohmann::json()), "p50");
    goals.push_back(
        goal("offline turn latency beyond the silence threshold, median (ms)", "< 300 ms", beyond, beyond < 300.0));
    const double first =
        p(t["streaming"]["stages"].value("first_audio_after_first_sentence_ms", nlohmann::json()), "p50");
    goals.push_back(
        goal("streamed reply: first audio after the first sentence, median (ms)", "< 150 ms", first, first < 150.0));
    const double stop = p(t["barge_in"].value("onset_to_stop_ms", nlohmann::json()), "max");
    goals.push_back(goal("barge-in: speech onset to the robot stopped, worst (ms)", "< 150 ms", stop, stop < 150.0));
  }
  if (results.contains("seqnn_inference")) {
    // Issue 18: one 10 s window through the largest rupture model a search tries, one core.
    const double worst = results["seqnn_inference"]["worst_p50_ms"].get<double>();
    goals.push_back(
        goal("rupture model inference per 10 s window (Predictor), worst p50 over the searched sizes (ms, CPU)",
             "< 1 ms", worst, worst < 1.0));
  }
  return goals;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc >= 2 && std::string(argv[1]) == "--cold-child") {
    if (argc != 6) return 2;
    try {
      return cold_start_child(argv[2], argv[3], argv[4], std::stoll(argv[5]));
    } catch (const std::exception& e) {
      std::fprintf(stderr, "cold-start child: %s\n", e.what());
      return 1;
    }
  }

  Settings settings;
  settings.plugin_dir = VITA_BENCH_PLUGIN_DIR;
  std::string out = "bench.json";
  const std::set<std::string> sections{"bus",    "tree",   "cold",     "face",       "vision", "kernels",
                                       "action", "policy", "language", "moderation", "audio",  "tts",
                                       "stt",    "turn",   "ros",      "robots",     "seqnn"};
  std::set<std::string> only = sections;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "vita_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--quick") {
      settings.quick = true;
    } else if (a == "--out") {
      out = value();
    } else if (a == "--plugins") {
      settings.plugin_dir = value();
    } else if (a == "--only") {
      only.clear();
      std::stringstream list(value());
      for (std::string item; std::getline(list, item, ',');) {
        if (!sections.count(item)) {
          std::fprintf(stderr, "vita_bench: unknown benchmark '%s'\n", item.c_str());
          return 2;
        }
        only.insert(item);
      }
    } else if (a == "--transports") {
      settings.transports.clear();
      std::stringstream list(value());
      for (std::string item; std::getline(list, item, ',');) {
        if (item != "inproc" && item != "ipc" && item != "tcp") {
          std::fprintf(stderr, "vita_bench: unknown transport '%s'\n", item.c_str());
          return 2;
        }
        settings.transports.push_back(item);
      }
    } else if (a == "--bus-samples" || a == "--bus-rounds") {
      const std::string text = value();
      int n = 0;
      try {
        std::size_t used = 0;
        n = std::stoi(text, &used);
        if (used != text.size()) n = 0;
      } catch (const std::exception&) {
        n = 0;
      }
      if (n < 1 || n > 1000000) {
        std::fprintf(stderr, "vita_bench: %s needs a whole number from 1 to 1000000, not '%s'\n", a.c_str(),
                     text.c_str());
        return 2;
      }
      (a == "--bus-samples" ? settings.bus_samples : settings.bus_rounds) = n;
    } else if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "vita_bench: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  std::error_code ec;
  settings.self_exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) settings.self_exe = argv[0];
  settings.plugin_dir = std::filesystem::absolute(settings.plugin_dir);

  json results;
  results["vita_bench"] = {{"version", 1}, {"quick", settings.quick}};
  results["machine"] = machine_info();
  const auto& m = results["machine"];
  std::printf("vita_bench%s — %s, %d CPU(s), %s, %s, load %s\n", settings.quick ? " --quick" : "",
              m["cpu_model"].get<std::string>().c_str(), m["nproc"].get<int>(), m["kernel"].get<std::string>().c_str(),
              m["date"].get<std::string>().c_str(), m["load_average_start"].dump().c_str());
  std::fflush(stdout);

  try {
    auto section = [&](const char* name, const char* key, auto run) {
      if (!only.count(name)) return;
      ForeignLoad load;
      results[key] = run(settings);
      results["machine"]["load_during"][key] = load.finish();
      const auto& l = results["machine"]["load_during"][key];
      std::printf("  (meanwhile other processes used %.2f cores on average, steal %.2f, over %.1f s)\n",
                  l["other_processes_cores"].get<double>(), l["steal_cores"].get<double>(), l["seconds"].get<double>());
      std::fflush(stdout);
    };
    section("bus", "bus", run_bus_latency);
    section("tree", "tree", run_tree_lateness);
    section("cold", "cold_start", run_cold_start);
    section("face", "face_expression", run_face_expression);
    section("vision", "face_chain", run_face_chain);
    section("kernels", "conv_kernels", run_conv_kernels);
    section("action", "face_action", run_face_action);
    section("policy", "policy", run_policy_decide);
    section("language", "language", run_template_generate);
    section("moderation", "moderation", run_moderation_check);
    section("audio", "audio_dsp", run_audio_dsp);
    section("tts", "tts", run_tts);
    section("stt", "stt", run_stt);
    section("turn", "turn_latency", run_turn_latency);
    section("ros", "ros", run_ros_qtrobot);
    section("robots", "robot_http", run_robot_http);
    section("seqnn", "seqnn_inference", run_seqnn_inference);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vita_bench: %s\n", e.what());
    return 1;
  }
  results["machine"]["load_average_end"] = load_average();
  results["goals"] = evaluate_goals(results);

  std::printf("\n== Goals ==\n");
  for (const auto& g : results["goals"]) {
    std::string interval;
    if (g.contains("interval95"))
      interval = "; 95% interval " + fmt_fixed(g["interval95"][0].get<double>(), 2) + ".." +
                 fmt_fixed(g["interval95"][1].get<double>(), 2);
    std::printf("  [%s] %-44s %10.3f  (target %s%s)\n", g["met"].get<bool>() ? " met " : "MISSED",
                g["goal"].get<std::string>().c_str(), g["measured"].get<double>(),
                g["target"].get<std::string>().c_str(), interval.c_str());
  }

  std::ofstream file(out, std::ios::trunc);
  file << results.dump(2) << '\n';
  if (!file) {
    std::fprintf(stderr, "vita_bench: cannot write %s\n", out.c_str());
    return 1;
  }
  std::printf("\nwrote %s\n", out.c_str());
  return 0;
}
