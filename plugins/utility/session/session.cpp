// utility.session: the memory of one coaching session. It knows the study (which exercise
// a week has), turns each end of turn into the policy's 11-float state and the reward of the
// policy's previous action, counts actions and ruptures, keeps the facial-valence baseline,
// and writes the session record: one directory per session with session.json, turns.jsonl
// (one line per turn, fsynced) and events.jsonl. The behaviour tree calls it; see
// docs/session-protocol.md for the state and reward.
#include <vita/vita.hpp>

#include <toml++/toml.h>
#include <vita_toml_read/read.hpp>
#include <vita_toml_read/value.hpp>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <limits>
#include <optional>
#include <set>

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::vector<std::string> kExercises = {"savouring", "gratitude", "accomplishment", "optimism"};
const std::vector<std::string> kActions = {"summarise", "follow_up", "new_episode", "repair"};
// The end reason of a session whose record could not be written, and what its services answer then.
const char* const kRecordsUnwritable = "records_unwritable";
const char* const kReserveName = ".end-reserve";  // see Session::reserve_space
const char* const kCannotGoOn = "the session record cannot be written, so the session ends: ";

struct Study {
  std::string name;
  std::vector<std::string> weeks;
  int turns = 8;
  int rupture_threshold = 3;
  double baseline_s = 60;
  bool store_names = false;
  bool record_features = false;  // keep the per-second audio and face features (opt-in)
};

Study load_study(const fs::path& file) {
  toml::table t;
  try {
    t = vita::toml_read::parse_file(file, "study file");
  } catch (const vita::toml_read::Error& e) {
    throw vita::ConfigError("study", e.what());
  }
  const toml::table* s = t["study"].as_table();
  if (!s) throw vita::ConfigError("study", file.string() + ": missing [study] table");
  // At the key's value, or at [study] for a key it lacks. A study's messages name the line
  // alone, as they always have (scripts and the tests read "study.toml:3: study.records").
  auto where = [&](const char* key) {
    const auto* n = s->get(key);
    vita::toml_read::Place at = vita::toml_read::place(file.string(), n ? n : s, std::string("study.") + key);
    at.column = 0;
    return at;
  };
  auto fail = [&](const char* key, const std::string& text) {
    throw vita::ConfigError("study", vita::toml_read::message(where(key), text));
  };
  Study st;
  st.name = s->get_as<std::string>("name") ? s->get_as<std::string>("name")->get() : file.stem().string();
  const toml::array* weeks = s->get_as<toml::array>("weeks");
  if (!weeks || weeks->empty()) fail("weeks", "expected a list of exercise ids");
  for (const auto& w : *weeks) {
    const auto* id = w.as_string();
    if (!id || std::find(kExercises.begin(), kExercises.end(), id->get()) == kExercises.end())
      fail("weeks", "unknown exercise; expected one of savouring, gratitude, accomplishment, optimism");
    st.weeks.push_back(id->get());
  }
  auto integer = [&](const char* key, int fallback, int lo) {
    const auto* n = s->get(key);
    if (!n) return fallback;
    const auto v = n->value<int64_t>();
    // Above an int's range it would wrap round to a negative count.
    if (!v || *v < lo || *v > std::numeric_limits<int>::max())
      fail(key, "expected an integer >= " + std::to_string(lo));
    return static_cast<int>(*v);
  };
  st.turns = integer("turns", 8, 1);
  st.rupture_threshold = integer("rupture_threshold", 3, 0);
  if (const auto* n = s->get("baseline_s")) {
    const auto v = n->value<double>();
    // NaN compares false with 0 and was taken as a baseline that never ends.
    if (!v || !std::isfinite(*v) || *v < 0) fail("baseline_s", "expected seconds >= 0");
    st.baseline_s = *v;
  }
  // Where sessions write is the pipeline's to say (its `records` and `models`, by default
  // under the working directory), not the study's: one study runs in many labs.
  for (const char* key : {"records", "models"})
    if (s->get(key))
      fail(key, std::string("no longer read; a session writes to the pipeline's ") + key + " directory ([pipeline] " +
                    key + ", vita run --" + key + " DIR; by default ./" + key + ")");
  if (const auto b = s->get_as<bool>("store_names")) st.store_names = b->get();
  if (const auto* n = s->get("record_features")) {
    if (!n->is_boolean()) fail("record_features", "expected true or false");
    st.record_features = n->as_boolean()->get();
  }
  return st;
}

// A file of the record could not be written (a full disk, a read-only one, a file size
// limit): the session cannot go on, and ends as "records_unwritable" with this as the detail.
class RecordError : public std::runtime_error {
 public:
  RecordError(const std::string& doing, const fs::path& file, int error)
      : std::runtime_error(doing + " " + file.string() + ": " + std::strerror(error)) {}
};

// Appends `text` (whole lines) to `file` whole or not at all: a write that fails part-way is
// taken back, so that a full disk leaves no torn line. With `sync`, durably: a kill -9 right
// after this call loses nothing.
void append_whole(int fd, const std::string& text, const fs::path& file, bool sync) {
  struct stat before {};
  if (::fstat(fd, &before) != 0) throw RecordError("writing", file, errno);
  const char* p = text.data();
  std::size_t left = text.size();
  int error = 0;
  while (left > 0 && error == 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      error = n < 0 ? errno : ENOSPC;  // a write of nothing is a full disk by another name
      break;
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (error == 0 && sync && ::fsync(fd) != 0) error = errno;
  if (error != 0) {
    // Shrinking a file needs no space, so this works on a full disk too.
    if (::ftruncate(fd, before.st_size) == 0 && sync) ::fsync(fd);
    throw RecordError("writing", file, error);
  }
}

// Replaces `file` with `text` atomically (a temporary file, fsynced, then renamed over it); a
// failure leaves `file` as it was and no temporary file behind.
void write_atomically(const fs::path& file, const std::string& text) {
  const fs::path tmp = file.string() + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw RecordError("writing", tmp, errno);
  try {
    append_whole(fd, text, tmp, true);
  } catch (...) {
    ::close(fd);
    ::unlink(tmp.c_str());
    throw;
  }
  ::close(fd);
  if (::rename(tmp.c_str(), file.c_str()) != 0) {
    const int error = errno;
    ::unlink(tmp.c_str());
    throw RecordError("replacing", file, error);
  }
}

std::string utc_stamp() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &tm);
  return buf;
}

double number_or(const json& j, const char* key, double fallback) {
  auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : fallback;
}

// One modality's per-second features kept with the session (the study's record_features):
// features-<modality>.csv, `session_s` then the names of the first vector that came, one row
// per vector, each written whole as it comes (no buffer in the process), so that a session
// killed mid-way keeps what it had. Later vectors are written under the first one's names.
struct FeatureTable {
  std::string modality;
  int fd = -1;
  std::vector<std::string> names;
  long long rows = 0;
  bool warned = false;  // about a vector whose names the header does not have

  std::string file_name() const { return "features-" + modality + ".csv"; }
};

class Session final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("utility.session", vita::Kind::utility, "Session state, reward, counts and the session record");
    c.optional_input("valence", "features", "Facial valence per frame (a feature named \"valence\")");
    c.optional_input("rupture", "event",
                     "One event per detected interaction rupture; detector.rupture's rupture_probability events "
                     "(one per window) are kept in events.jsonl and not counted");
    c.optional_input("log", "any", "Anything else to keep in events.jsonl");
    c.optional_input("speech_features", "event",
                     "detector.speech_features' `turn` events (speech_features per end of turn): each goes into its "
                     "turn's line of turns.jsonl, matched by the turn's start_s and end_s; after its end_of_input no "
                     "line waits for them");
    c.optional_input("audio_features", "features",
                     "Per-second voice features (detector.speech_features' `seconds`): kept in features-audio.csv "
                     "when the study says record_features = true");
    c.optional_input("face_features", "features",
                     "Per-second face features (detector.face_action's `per_second`): kept in features-face.csv when "
                     "the study says record_features = true");
    c.output("alert", "event", "label alert: flagged coachee input, for the researcher");
    c.output("baseline", "event",
             "label valence_baseline, once per session when the baseline span is over: {min, max, samples, span_s}");
    c.output("started", "event",
             "label session_started, once, from begin: {coachee, week, exercise}; stamped with the session's start, "
             "where a simulated coachee starts its clock");
    c.offer("begin", "record", "record", "Starts the session: {coachee, week, vita} -> {exercise, turns, ...}");
    c.offer("observe", "record", "record",
            "An end of turn {text, speech_s, silence_s, measured} -> {state, reward, forced}");
    c.offer("record_turn", "record", "record", "Appends the finished turn (action, line, moderation, latencies)");
    c.offer("end", "record", "record", "Ends the session {reason, detail?, flagged?} and closes the record");
    c.param("study", vita::ParamType::path, "The study file (configs/studies/...)").def(nullptr);
    c.param("records", vita::ParamType::path,
            "Where session records go (default: the pipeline's records directory, ./records unless [pipeline] "
            "records or vita run --records says otherwise)")
        .def("{records}");
    c.param("window_s", vita::ParamType::number, "Rupture window length for the state").def(10.0).range(1, 600);
    c.param("clock", vita::ParamType::string,
            "steady: session time is the steady clock; inputs: session time is the stamps of the input messages "
            "only, from the start on (simulated or replayed sessions that run faster than real time)")
        .def("steady")
        .one_of({"steady", "inputs"});
    c.param("speech_features_wait_ms", vita::ParamType::integer,
            "How long (wall clock) the line of a turn measured from audio waits for the turn's speech features when "
            "they have not come by record_turn, once a features node has sent any (0: never wait)")
        .def(3000)
        .range(0, 60000);
    return c;
  }

  void configure(const vita::Params& p) override {
    study_file_ = p.get<std::string>("study");
    study_ = load_study(study_file_);
    records_ = p.get<std::string>("records");
    if (records_.empty())
      throw vita::ConfigError("records", "records: expected the directory of session records, got \"\"");
    window_s_ = p.get<double>("window_s");
    clock_follows_inputs_ = p.get<std::string>("clock") == "inputs";
    features_wait_ = std::chrono::milliseconds(p.get<long long>("speech_features_wait_ms"));
  }

  void on_message(vita::Context& ctx, const vita::Input& in) override {
    // A features node is wired: from now on a turn's line waits for its features.
    if (in.port == "speech_features") features_wired_ = true;
    if (!started_ || records_failed_) return;
    guarded(ctx, [&] { take_input(ctx, in); });
  }

  void take_input(vita::Context& ctx, const vita::Input& in) {
    latest_input_ns_ = std::max(latest_input_ns_, in.message.header.steady_ns);
    if (in.port == "valence") {
      const auto f = vita::msg::FeatureVector::from_message(in.message);
      for (std::size_t i = 0; i < f.names.size(); ++i)
        if (f.names[i] == "valence") add_valence(f.values[static_cast<Eigen::Index>(i)], in.message.header.steady_ns);
      announce_baseline(ctx, in.message.header.steady_ns);
    } else if (in.port == "rupture") {
      // detector.rupture's per-window probabilities come here too, for the record (events.jsonl
      // says what each window was judged on); only the rupture events count.
      if (in.message.type != vita::msg::Event::type_name ||
          vita::msg::Event::from_message(in.message).label != "rupture_probability") {
        ++ruptures_;
        ++ruptures_since_repair_;
        rupture_windows_.insert(window_of(in.message.header.steady_ns));
      }
    } else if (in.port == "audio_features" || in.port == "face_features") {
      if (study_.record_features)
        keep_features(ctx, in.port == "audio_features" ? audio_table_ : face_table_, in.message);
    } else if (in.port == "speech_features") {
      const auto e = vita::msg::Event::from_message(in.message);
      if (e.label == "speech_features") take_speech_features(ctx, e.data);
      if (e.label == "end_of_input") {
        // The features node has summarised its last turn: a line still waiting goes now.
        features_ended_ = true;
        write_held_line(ctx);
      }
    }
    log_event(in.message);
  }

  void on_timer(vita::Context& ctx, int timer_id) override {
    if (timer_id != held_timer_ || held_line_.is_null()) return;
    ctx.log().warn("no speech features for turn {} within {} ms; its line is written without them",
                   held_line_.value("turn", -1), features_wait_.count());
    guarded(ctx, [&] { write_held_line(ctx); });
  }

  vita::Message on_request(vita::Context& ctx, std::string_view service, const vita::Message& request) override {
    const json fields = vita::msg::Record::from_message(request).fields;
    json reply;
    guarded(ctx, [&] {
      if (service == "begin") reply = begin(ctx, fields);
      else if (service == "observe") {
        announce_baseline(ctx, session_now());
        reply = observe(fields);
      } else if (service == "record_turn") reply = record_turn(ctx, fields);
      else if (service == "end") reply = end(ctx, fields);
      else throw std::runtime_error("unknown service " + std::string(service));
    });
    vita::msg::Record r;
    r.fields = std::move(reply);
    return r.to_message();
  }

  void stop(vita::Context& ctx) override {
    // Why the pipeline stopped (a node's request_stop, a failed node, a signal) goes beside
    // the reason, which stays one of a few words so that records can be counted by it.
    if (started_ && !ended_) {
      try {
        finish(ctx, "stopped before the session ended", ctx.stop_reason());
      } catch (const RecordError& e) {
        records_unwritable(ctx, e.what());
      }
    }
    release_reserve();  // however the session went, no reserve outlives it
    close_files();
  }

 private:
  json begin(vita::Context& ctx, const json& f) {
    if (started_) throw std::runtime_error("the session has already begun");
    coachee_ = f.value("coachee", std::string());
    if (coachee_.empty() || coachee_.find_first_of("/\\") != std::string::npos || coachee_ == "." || coachee_ == "..")
      throw std::runtime_error("begin needs a coachee id without slashes (got \"" + coachee_ + "\")");
    const json& w = f.contains("week") ? f["week"] : json();
    if (!w.is_number_integer() || w.get<int>() < 1 || w.get<int>() > static_cast<int>(study_.weeks.size()))
      throw std::runtime_error("week must be 1.." + std::to_string(study_.weeks.size()) + " for study '" + study_.name +
                               "', got " + w.dump());
    week_ = w.get<int>();
    exercise_ = study_.weeks[static_cast<std::size_t>(week_ - 1)];
    exercise_index_ = static_cast<int>(std::find(kExercises.begin(), kExercises.end(), exercise_) - kExercises.begin());
    start_ns_ = vita::steady_now_ns();

    dir_ = records_ / coachee_ / ("week" + std::to_string(week_) + "-" + utc_stamp());
    for (int n = 2; fs::exists(dir_); ++n) dir_ = dir_.string() + "-" + std::to_string(n);
    fs::create_directories(dir_);
    try {
      turns_fd_ = open_append(dir_ / "turns.jsonl");
      events_fd_ = open_append(dir_ / "events.jsonl");
      write_atomically(dir_ / "session.json", begin_meta(f).dump(2) + "\n");
      reserve_space(ctx);
    } catch (const RecordError&) {
      // No session began: a directory without its session.json would only be clutter.
      close_files();
      std::error_code ec;
      for (const char* part : {"turns.jsonl", "events.jsonl"}) fs::remove(dir_ / part, ec);
      fs::remove(dir_, ec);
      throw;
    }
    started_ = true;
    // Stamped with start_ns_ itself: a simulated coachee counts its simulated time from this
    // stamp, so both clocks have one origin whatever the time between here and the robot's
    // first line (a record's fsync, a busy machine).
    vita::msg::Event e;
    e.label = "session_started";
    e.data = {{"coachee", coachee_}, {"week", week_}, {"exercise", exercise_}};
    e.header.steady_ns = start_ns_;
    e.header.wall_ns = vita::wall_now_ns() - (vita::steady_now_ns() - start_ns_);
    ctx.publish("started", e.to_message());
    return {{"coachee", coachee_},
            {"week", week_},
            {"exercise", exercise_},
            {"exercise_index", exercise_index_},
            {"turns", study_.turns},
            {"first_week", week_ == 1},
            {"next_exercise",
             week_ < static_cast<int>(study_.weeks.size()) ? study_.weeks[static_cast<std::size_t>(week_)] : ""},
            {"record_dir", dir_.string()}};
  }

  const json& begin_meta(const json& f) {
    meta_ = {{"coachee", coachee_},
             {"week", week_},
             {"exercise", exercise_},
             {"study", {{"name", study_.name}, {"file", study_file_}, {"turns", study_.turns}}},
             {"started_utc", utc_stamp()},
             {"vita", f.value("vita", json::object())},
             {"record_format", 1}};
    if (study_.store_names && f.contains("name")) meta_["name"] = f["name"];
    return meta_;
  }

  json observe(const json& f) {
    require_started("observe");
    const double speech_s = std::max(0.0, number_or(f, "speech_s", 0.0));
    const double silence_s = std::max(0.0, number_or(f, "silence_s", 0.0));
    const std::int64_t now = session_now();

    // The reward of the policy's previous action is how the coachee answered it.
    const double sd = 20.0 * std::min(speech_s, 30.0) / 30.0 - 10.0;
    std::optional<double> valence;
    if (turn_valence_n_ > 0) valence = turn_valence_sum_ / turn_valence_n_;
    double fv = 0.0;
    // The range FV is scaled by: the session's baseline once it exists and spans something.
    const bool from_baseline = baseline_ready(now) && vmax_ > vmin_;
    const double lo = from_baseline ? vmin_ : -10.0, hi = from_baseline ? vmax_ : 10.0;
    if (valence) fv = std::clamp(20.0 * (*valence - lo) / (hi - lo) - 10.0, -10.0, 10.0);
    json reward = last_action_.empty() ? json() : json(sd + fv);

    std::vector<double> state(11, 0.0);
    state[static_cast<std::size_t>(exercise_index_)] = 1.0;
    state[4] = silence_s / 10.0;
    state[5] = speech_s;
    for (int a = 0; a < 3; ++a) state[6 + static_cast<std::size_t>(a)] = counts_[static_cast<std::size_t>(a)];
    const long long windows = window_of(now) + 1;
    const auto with = static_cast<long long>(rupture_windows_.size());
    state[9] = static_cast<double>(std::max(0LL, windows - with));
    state[10] = static_cast<double>(with);

    json forced = nullptr;
    if (ruptures_since_repair_ > study_.rupture_threshold) forced = "repair";

    pending_ = {{"turn", turn_},
                {"coachee_text", f.value("text", std::string())},
                {"measured", f.value("measured", std::string("unknown"))},
                {"speech_s", speech_s},
                {"silence_s", silence_s},
                {"valence", valence ? json(*valence) : json()},
                {"valence_samples", turn_valence_n_},
                {"state", state},
                {"reward", reward},
                {"reward_terms",
                 {{"sd", sd},
                  {"fv", fv},
                  {"fv_from_valence", valence.has_value()},
                  {"vmin", lo},
                  {"vmax", hi},
                  {"range", from_baseline ? "baseline" : "default"}}},
                {"reward_for", last_action_.empty() ? json() : json(last_action_)},
                {"ruptures", ruptures_}};
    // An answer that began over the robot's line (detector.vad's barge-in) is recorded as such.
    if (auto it = f.find("barge_in"); it != f.end() && it->is_boolean()) pending_["barge_in"] = *it;
    // A turn measured from audio has a span in stream seconds: its speech features name the same.
    pending_span_.reset();
    if (f.contains("start_s") && f["start_s"].is_number() && f.contains("end_s") && f["end_s"].is_number())
      pending_span_ = Span{f["start_s"].get<double>(), f["end_s"].get<double>()};
    turn_valence_sum_ = 0;
    turn_valence_n_ = 0;
    return {{"state", state}, {"reward", reward},      {"forced", forced},
            {"turn", turn_},  {"ruptures", ruptures_}, {"valence", pending_["valence"]}};
  }

  json record_turn(vita::Context& ctx, const json& f) {
    require_started("record_turn");
    write_held_line(ctx);  // the previous turn's line goes first, with or without its features
    json line = pending_.is_null() ? json::object() : pending_;
    line["t_wall_ns"] = vita::wall_now_ns();
    for (auto it = f.begin(); it != f.end(); ++it) line[it.key()] = it.value();
    if (f.contains("action") && f["action"].is_object()) {
      const std::string action = f["action"].value("action", std::string());
      auto a = std::find(kActions.begin(), kActions.end(), action);
      if (a == kActions.end()) throw std::runtime_error("record_turn: unknown action '" + action + "'");
      const auto index = static_cast<std::size_t>(a - kActions.begin());
      if (index < 3) counts_[index] += 1;
      if (action == "repair") ruptures_since_repair_ = 0;
      last_action_ = action;
    }
    std::optional<Span> span = pending_span_;
    pending_ = nullptr;
    pending_span_.reset();
    ++turn_;
    if (span && attach_speech_features(line, *span)) {
      write_line(line);
    } else if (span && features_wired_ && !features_ended_ && features_wait_.count() > 0) {
      // The features node is still summarising this turn (it needs the audio past its end):
      // the line waits for them, bounded, and goes before any later line in any case.
      held_line_ = std::move(line);
      held_span_ = *span;
      held_timer_ = ctx.add_timer(features_wait_);
    } else {
      write_line(line);
    }
    return {{"turn", turn_}, {"counts", counts_}};
  }

  struct Span {
    double start_s = 0, end_s = 0;
    bool matches(const json& data) const {
      constexpr double kSlack = 1e-6;  // the same doubles, through MessagePack and the blackboard
      return std::abs(data.value("start_s", -1.0) - start_s) < kSlack &&
             std::abs(data.value("end_s", -1.0) - end_s) < kSlack;
    }
  };

  void write_line(const json& line) {
    append_whole(turns_fd_, line.dump(-1, ' ', false, json::error_handler_t::replace) + "\n", dir_ / "turns.jsonl",
                 true);
    ++lines_written_;
  }

  // Moves the features of the turn spanning `span` (if they came) into `line`.
  bool attach_speech_features(json& line, const Span& span) {
    for (auto it = features_.begin(); it != features_.end(); ++it) {
      if (!span.matches(*it)) continue;
      json features = std::move(*it);
      features_.erase(it);
      features.erase("turn");  // the features node's own count, not the session's turn
      line["speech_features"] = std::move(features);
      return true;
    }
    return false;
  }

  void take_speech_features(vita::Context& ctx, const json& data) {
    features_.push_back(data);
    if (!held_line_.is_null() && attach_speech_features(held_line_, held_span_)) {
      write_held_line(ctx);
      return;
    }
    // Features of turns the session never records (a turn dropped by the tree) are not kept
    // for ever; events.jsonl has every one of them anyway.
    constexpr std::size_t kKept = 16;
    if (features_.size() > kKept) features_.pop_front();
  }

  void write_held_line(vita::Context& ctx) {
    if (held_line_.is_null()) return;
    ctx.cancel_timer(held_timer_);
    json line = std::move(held_line_);
    held_line_ = nullptr;  // written now or, if the record cannot take it, never
    if (!line.contains("speech_features")) line["speech_features"] = nullptr;
    write_line(line);
  }

  json end(vita::Context& ctx, const json& f) {
    require_started("end");
    const std::string reason = f.value("reason", std::string("completed"));
    if (f.value("flagged", false)) {
      vita::msg::Event alert;
      alert.label = "alert";
      alert.data = {{"coachee", coachee_},
                    {"week", week_},
                    {"reason", reason},
                    {"text", f.value("text", std::string())},
                    {"categories", f.value("categories", json::object())},
                    {"record_dir", dir_.string()}};
      ctx.publish("alert", alert.to_message());
    }
    // What went wrong, as the tree had it: a robot's error may be a string or a whole object.
    const json detail = f.value("detail", json());
    finish(ctx, reason, detail.is_string() ? detail.get<std::string>() : detail.is_null() ? "" : detail.dump());
    return {{"turns", turn_}, {"record_dir", dir_.string()}, {"reason", reason}};
  }

  void finish(vita::Context& ctx, const std::string& reason, const std::string& detail) {
    write_held_line(ctx);
    close_meta(reason, detail);
    release_reserve();
    write_atomically(dir_ / "session.json", meta_.dump(2) + "\n");
    ended_ = true;
  }

  // Runs `f`; when a file of the record cannot be written, the session ends (records_unwritable)
  // and the caller fails: the service call, or the node for an input or a timer.
  template <class F>
  void guarded(vita::Context& ctx, F&& f) {
    try {
      f();
    } catch (const RecordError& e) {
      records_unwritable(ctx, e.what());
      throw std::runtime_error(kCannotGoOn + std::string(e.what()));
    }
  }

  // A file of the record could not be written: the session ends here, as "records_unwritable",
  // and session.json says so if it still can; if it cannot either, it keeps the session's
  // beginning (no end reason), which readers take for an interrupted session.
  void records_unwritable(vita::Context& ctx, const std::string& what) {
    ctx.log().error("{}: {}; the session ends", kRecordsUnwritable, what);
    records_failed_ = true;
    if (!started_ || ended_) return;
    ended_ = true;
    release_reserve();  // on a full disk, the room for the lines below
    try {
      write_held_line(ctx);  // a line waiting for its features may still fit if events.jsonl was the file
    } catch (const RecordError& e) {
      ctx.log().error("{}: a line waiting for its speech features is lost: {}", kRecordsUnwritable, e.what());
    }
    close_meta(kRecordsUnwritable, what);
    try {
      write_atomically(dir_ / "session.json", meta_.dump(2) + "\n");
    } catch (const RecordError& e) {
      ctx.log().error("{}: {}; session.json keeps the session's beginning, and readers take it for interrupted",
                      kRecordsUnwritable, e.what());
    }
  }

  // The end's session.json is a new file (replaced atomically), so on a disk that turns.jsonl
  // has filled it would find no room. A file allocated at begin keeps that room, and is
  // removed just before the end is written. A kill -9 leaves it behind; readers ignore it.
  static constexpr off_t kReserveBytes = 64 * 1024;

  void reserve_space(vita::Context& ctx) {
    const fs::path file = dir_ / kReserveName;
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int error = fd < 0 ? errno : ::posix_fallocate(fd, 0, kReserveBytes);
    if (fd >= 0) ::close(fd);
    if (error == 0) return;
    ::unlink(file.c_str());
    ctx.log().warn(
        "no room kept for the end of the session record ({}: {}); a disk that fills up may leave it "
        "without its end",
        file.string(), std::strerror(error));
  }

  void release_reserve() {
    if (!dir_.empty()) ::unlink((dir_ / kReserveName).c_str());
  }

  void close_meta(const std::string& reason, const std::string& detail) {
    meta_["ended_utc"] = utc_stamp();
    meta_["end_reason"] = reason;
    if (!detail.empty()) meta_["end_detail"] = detail;
    meta_["turns_recorded"] = lines_written_;  // the lines of turns.jsonl
    if (study_.record_features) {
      json kept = json::object();
      for (const FeatureTable* t : {&audio_table_, &face_table_})
        if (t->fd >= 0) kept[t->modality] = {{"file", t->file_name()}, {"rows", t->rows}};
      meta_["features"] = kept;
    }
    meta_["ruptures"] = ruptures_;
    if (!baseline_announced_)  // the session ended inside the span, or without valence
      meta_["valence_baseline"] = {{"ready", false},
                                   {"min", baseline_n_ ? json(vmin_) : json()},
                                   {"max", baseline_n_ ? json(vmax_) : json()},
                                   {"samples", baseline_n_},
                                   {"span_s", study_.baseline_s}};
    meta_["action_counts"] = counts_;
  }

  void keep_features(vita::Context& ctx, FeatureTable& table, const vita::Message& m) {
    const auto f = vita::msg::FeatureVector::from_message(m);
    const fs::path file = dir_ / table.file_name();
    char cell[64];
    std::string text;
    if (table.fd < 0) {
      table.fd = open_append(file);
      table.names = f.names;
      text = "session_s";
      for (const auto& n : table.names) text += "," + n;
      text += "\n";
    }
    // Session seconds, the clock of the record and of an annotator's spans on the session's video.
    std::snprintf(cell, sizeof cell, "%.3f", static_cast<double>(m.header.steady_ns - start_ns_) / 1e9);
    text += cell;
    std::vector<std::string> lacking;
    for (std::size_t i = 0; i < f.names.size(); ++i)
      if (std::find(table.names.begin(), table.names.end(), f.names[i]) == table.names.end())
        lacking.push_back(f.names[i]);
    for (const auto& name : table.names) {
      text += ",";
      const auto at = std::find(f.names.begin(), f.names.end(), name);
      if (at == f.names.end()) continue;  // an empty cell
      const double v = f.values[static_cast<Eigen::Index>(at - f.names.begin())];
      if (!std::isfinite(v)) continue;
      std::snprintf(cell, sizeof cell, "%.9g", v);
      text += cell;
    }
    text += "\n";
    if (!lacking.empty() && !table.warned) {
      table.warned = true;
      std::string list;
      for (const auto& n : lacking) list += (list.empty() ? "" : ", ") + n;
      ctx.log().warn(
          "{} features from {} have names that {} lacks (its header is the first vector's): {}; their "
          "values are not kept",
          table.modality, m.header.source, table.file_name(), list);
    }
    append_whole(table.fd, text, file, false);
    ++table.rows;
  }

  void log_event(const vita::Message& m) {
    if (events_fd_ < 0) return;
    json line = {
        {"t_wall_ns", m.header.wall_ns}, {"source", m.header.source}, {"type", m.type}, {"body", m.body.json()}};
    if (m.type == vita::msg::FeatureVector::type_name) line.erase("body");  // values are in blobs
    // Flushed by the kernel's page cache; turns.jsonl is the file that is fsynced per turn.
    append_whole(events_fd_, line.dump(-1, ' ', false, json::error_handler_t::replace) + "\n", dir_ / "events.jsonl",
                 false);
  }

  // Once the baseline span is over: publishes the baseline and keeps it for session.json (written
  // at the end; every turn line has the range too), so the record says which range scaled the
  // FV term of every later turn. No file is written here: this runs between a session's inputs
  // and its requests, whose order a slow fsync would change.
  void announce_baseline(vita::Context& ctx, std::int64_t t_ns) {
    if (baseline_announced_ || !baseline_ready(t_ns)) return;
    baseline_announced_ = true;
    const json baseline = {{"ready", true},
                           {"min", vmin_},
                           {"max", vmax_},
                           {"samples", baseline_n_},
                           {"span_s", study_.baseline_s},
                           {"used", vmax_ > vmin_},
                           {"ready_at_s", static_cast<double>(t_ns - start_ns_) / 1e9}};
    meta_["valence_baseline"] = baseline;
    vita::msg::Event e;
    e.label = "valence_baseline";
    e.data = baseline;
    e.data["coachee"] = coachee_;
    e.data["week"] = week_;
    ctx.publish("baseline", e.to_message());
  }

  void add_valence(double v, std::int64_t t_ns) {
    turn_valence_sum_ += v;
    ++turn_valence_n_;
    if (!baseline_ready(t_ns)) {
      vmin_ = baseline_n_ ? std::min(vmin_, v) : v;
      vmax_ = baseline_n_ ? std::max(vmax_, v) : v;
      ++baseline_n_;
    }
  }

  // The session's clock; with clock = "inputs" it is the stamps of the inputs alone (a sensor
  // that simulates or replays time faster than real time), never the steady clock: how long
  // the host took to get there must not change a simulated session's state or reward.
  std::int64_t session_now() const {
    return clock_follows_inputs_ ? std::max(start_ns_, latest_input_ns_) : vita::steady_now_ns();
  }

  bool baseline_ready(std::int64_t t_ns) const {
    return baseline_n_ > 0 && static_cast<double>(t_ns - start_ns_) / 1e9 >= study_.baseline_s;
  }

  long long window_of(std::int64_t t_ns) const {
    return static_cast<long long>(std::max(0.0, static_cast<double>(t_ns - start_ns_) / 1e9 / window_s_));
  }

  void require_started(const char* what) const {
    if (!started_) throw std::runtime_error(std::string(what) + " before begin");
    if (ended_) throw std::runtime_error(std::string(what) + " after end");
  }

  static int open_append(const fs::path& file) {
    const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd < 0) throw RecordError("opening", file, errno);
    return fd;
  }

  void close_files() {
    if (turns_fd_ >= 0) ::close(turns_fd_);
    if (events_fd_ >= 0) {
      ::fsync(events_fd_);
      ::close(events_fd_);
    }
    turns_fd_ = events_fd_ = -1;
    for (FeatureTable* t : {&audio_table_, &face_table_})
      if (t->fd >= 0) {
        ::fsync(t->fd);
        ::close(t->fd);
        t->fd = -1;
      }
  }

  std::string study_file_;
  Study study_;
  fs::path records_;
  double window_s_ = 10;
  bool clock_follows_inputs_ = false;
  std::int64_t latest_input_ns_ = 0;
  bool started_ = false, ended_ = false;
  bool records_failed_ = false;  // a file of the record could not be written: nothing more is written
  std::string coachee_, exercise_, last_action_;
  int week_ = 0, exercise_index_ = 0, turn_ = 0;
  int lines_written_ = 0;
  std::int64_t start_ns_ = 0;
  fs::path dir_;
  int turns_fd_ = -1, events_fd_ = -1;
  FeatureTable audio_table_{"audio"}, face_table_{"face"};
  json meta_, pending_;
  std::optional<Span> pending_span_;  // the observed turn's speech, stream seconds
  std::deque<json> features_;         // speech_features data not yet in a line
  std::chrono::milliseconds features_wait_{0};
  json held_line_;  // a recorded turn's line waiting for its features
  Span held_span_;
  int held_timer_ = -1;
  bool features_ended_ = false;  // the features node's end_of_input came
  bool features_wired_ = false;
  std::vector<int> counts_ = {0, 0, 0};
  int ruptures_ = 0, ruptures_since_repair_ = 0;
  std::set<long long> rupture_windows_;
  double turn_valence_sum_ = 0, vmin_ = 0, vmax_ = 0;
  int turn_valence_n_ = 0, baseline_n_ = 0;
  bool baseline_announced_ = false;
};

}  // namespace

VITA_PLUGIN(Session)
