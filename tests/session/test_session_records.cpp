// Session records that outlive a full disk and a crash: the real `vita` binary runs the
// shipped pre-scripted session with a limit on the size of the files it writes
// (RLIMIT_FSIZE, with SIGXFSZ ignored, so the write that crosses it fails with EFBIG as a
// full disk fails with ENOSPC), or is killed with SIGKILL after some turns; then
// `vita export` and `vita train-policy` read the whole records tree.
#include <vita_test/process.hpp>
#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;
namespace vt = vita::test;
using Catch::Contains;
using nlohmann::json;

namespace {

const fs::path kPipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "vita-prescripted.toml";

std::string slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The raw lines of a file, each with its line end if it had one.
std::vector<std::string> raw_lines(const fs::path& file) {
  const std::string text = slurp(file);
  std::vector<std::string> lines;
  for (std::size_t start = 0; start < text.size();) {
    const std::size_t end = text.find('\n', start);
    const std::size_t stop = end == std::string::npos ? text.size() : end + 1;
    lines.push_back(text.substr(start, stop - start));
    start = stop;
  }
  return lines;
}

// Every line ends with its line end and is a JSON object: nothing torn.
void check_whole_lines(const fs::path& file) {
  INFO(file.string());
  for (const auto& line : raw_lines(file)) {
    REQUIRE(!line.empty());
    CHECK(line.back() == '\n');
    CHECK(json::parse(line, nullptr, false).is_object());
  }
}

// `vita run` of the pre-scripted session for `coachee`, writing records to `records`, with
// the answers of `input` on stdin and, when `max_file_bytes` is not 0, no file it writes
// allowed to grow past that many bytes. Output goes through a pipe (no file, so no limit).
vt::CommandResult run_limited(const fs::path& records, const std::string& coachee, const fs::path& input,
                              rlim_t max_file_bytes) {
  int out[2];
  REQUIRE(::pipe(out) == 0);
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    const int in = ::open(input.c_str(), O_RDONLY);
    ::dup2(in, 0);
    ::dup2(out[1], 1);
    ::dup2(out[1], 2);
    ::close(out[0]);
    if (max_file_bytes) {
      ::signal(SIGXFSZ, SIG_IGN);  // the write fails with EFBIG instead of killing the process
      const rlimit limit{max_file_bytes, max_file_bytes};
      if (::setrlimit(RLIMIT_FSIZE, &limit) != 0) ::_exit(126);
    }
    ::setenv("VITA_PLUGIN_PATH", "", 1);
    const std::string set = "session.records=\"" + records.string() + "\"";
    ::execl(VITA_EXE, VITA_EXE, "run", kPipeline.c_str(), "--coachee", coachee.c_str(), "--week", "1", "--set",
            set.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  ::close(out[1]);
  vt::CommandResult r;
  char buf[4096];
  for (ssize_t n; (n = ::read(out[0], buf, sizeof buf)) != 0;) {
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) break;
    r.out.append(buf, static_cast<std::size_t>(n));
  }
  ::close(out[0]);
  int status = 0;
  ::waitpid(child, &status, 0);
  r.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::vector<fs::path> sessions_of(const fs::path& records, const std::string& coachee) {
  std::vector<fs::path> found;
  if (fs::exists(records / coachee))
    for (const auto& e : fs::directory_iterator(records / coachee)) found.push_back(e.path());
  return found;
}

// One whole session without limits, to measure what its record holds.
fs::path reference_session(const vt::TempDir& dir, const fs::path& records, const std::string& coachee) {
  const auto input = dir.write("answers.txt", vt::kEightAnswers);
  const auto r = run_limited(records, coachee, input, 0);
  INFO(r.out);
  REQUIRE(r.status == 0);
  const auto found = sessions_of(records, coachee);
  REQUIRE(found.size() == 1);
  REQUIRE(raw_lines(found[0] / "turns.jsonl").size() == 8);
  return found[0];
}

std::vector<fs::path> files_named_like(const fs::path& root, const std::string& suffix) {
  std::vector<fs::path> found;
  for (const auto& e : fs::recursive_directory_iterator(root)) {
    const std::string name = e.path().filename().string();
    if (name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      found.push_back(e.path());
  }
  return found;
}

vt::CommandResult vita_cli(const std::string& args) {
  return vt::run_command("env VITA_PLUGIN_PATH= " + vt::shell_quote(VITA_EXE) + " " + args);
}

// The CSV `vita export` wrote: the header's cells and each row's cells (no quoted commas in
// the columns read here: the texts are the last columns but one).
struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  std::size_t column(const std::string& name) const {
    const auto it = std::find(header.begin(), header.end(), name);
    REQUIRE(it != header.end());
    return static_cast<std::size_t>(it - header.begin());
  }
};

std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> cells;
  std::string cell;
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cell += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.push_back(cell);
      cell.clear();
    } else {
      cell += c;
    }
  }
  cells.push_back(cell);
  return cells;
}

Csv read_csv(const fs::path& file) {
  Csv csv;
  std::ifstream in(file);
  std::string line;
  REQUIRE(std::getline(in, line));
  csv.header = split_csv(line);
  while (std::getline(in, line)) csv.rows.push_back(split_csv(line));
  return csv;
}

// The rows of `csv` whose coachee is `coachee`.
std::vector<std::vector<std::string>> rows_of(const Csv& csv, const std::string& coachee) {
  std::vector<std::vector<std::string>> rows;
  for (const auto& r : csv.rows)
    if (r.at(csv.column("coachee")) == coachee) rows.push_back(r);
  return rows;
}

}  // namespace

TEST_CASE("a disk that fills up mid-session: turn lines are whole, the record says why it ended, no temporary file",
          "[session][records][full_disk]") {
  vt::TempDir dir;
  const fs::path records = dir / "records";
  const fs::path ref = reference_session(dir, records, "REF");
  const auto lines = raw_lines(ref / "turns.jsonl");
  const auto final_meta_size = fs::file_size(ref / "session.json");

  // Room for two turn lines and half of the third; session.json (a file of its own) fits.
  const rlim_t limit = lines[0].size() + lines[1].size() + lines[2].size() / 2;
  REQUIRE(final_meta_size + 200 < limit);
  const auto r = run_limited(records, "FULL", dir / "answers.txt", limit);
  INFO(r.out);
  CHECK(r.status != 0);  // the session did not happen as the study says
  const auto found = sessions_of(records, "FULL");
  REQUIRE(found.size() == 1);
  const fs::path turns = found[0] / "turns.jsonl";

  check_whole_lines(turns);
  CHECK(raw_lines(turns).size() == 2);  // the third line is not there at all
  const json meta = vt::read_json(found[0] / "session.json");
  CHECK(meta["end_reason"] == "records_unwritable");
  CHECK_THAT(meta.value("end_detail", ""), Contains(turns.string()) && Contains(std::strerror(EFBIG)));
  CHECK(meta["turns_recorded"] == 2);
  CHECK(files_named_like(records, ".tmp").empty());
  CHECK(files_named_like(records, "-reserve").empty());  // ended sessions keep no reserve
  CHECK_THAT(r.out, Contains("session record: " + found[0].string() + " (records_unwritable: "));

  // The other session in the tree still exports, and so does this one, as it ended.
  const auto e =
      vita_cli("export " + vt::shell_quote(records.string()) + " --csv " + vt::shell_quote((dir / "t.csv").string()));
  INFO(e.out);
  REQUIRE(e.status == 0);
  const Csv csv = read_csv(dir / "t.csv");
  CHECK(rows_of(csv, "REF").size() == 8);
  const auto full = rows_of(csv, "FULL");
  REQUIRE(full.size() == 2);
  CHECK(full[1].at(csv.column("end_reason")) == "records_unwritable");
  CHECK(rows_of(csv, "REF")[0].at(csv.column("end_reason")) == "completed");
}

TEST_CASE("a disk too full for the end of the session: no session.json.tmp is left, and readers call it interrupted",
          "[session][records][full_disk]") {
  vt::TempDir dir;
  const fs::path ref = reference_session(dir, dir / "ref", "REF");
  const auto lines = raw_lines(ref / "turns.jsonl");
  const auto final_meta_size = fs::file_size(ref / "session.json");

  // Room for one turn line and half the next. The end's session.json names the turns.jsonl
  // that could not be written, so a long records path makes it too big for the limit, while
  // the session.json of the beginning, which names no path, fits.
  const rlim_t limit = lines[0].size() + lines[1].size() / 2;
  REQUIRE(final_meta_size + 200 < limit);
  fs::path records = dir / "records";
  while (records.string().size() < limit - final_meta_size + 200) records /= std::string(200, 'r');
  const auto r = run_limited(records, "FULL", dir / "answers.txt", limit);
  INFO(r.out);
  CHECK(r.status != 0);
  const auto found = sessions_of(records, "FULL");
  REQUIRE(found.size() == 1);
  check_whole_lines(found[0] / "turns.jsonl");
  CHECK(raw_lines(found[0] / "turns.jsonl").size() == 1);
  const json meta = vt::read_json(found[0] / "session.json");  // as the session began
  CHECK(meta["coachee"] == "FULL");
  CHECK_FALSE(meta.contains("end_reason"));
  CHECK(files_named_like(dir.path(), ".tmp").empty());
  // Why the record stops there is in the log: both files that could not be written.
  CHECK_THAT(r.out, Contains("records_unwritable") && Contains((found[0] / "turns.jsonl").string()) &&
                        Contains((found[0] / "session.json").string()));

  const auto e =
      vita_cli("export " + vt::shell_quote(records.string()) + " " + vt::shell_quote((dir / "ref").string()) +
               " --csv " + vt::shell_quote((dir / "t.csv").string()));
  INFO(e.out);
  REQUIRE(e.status == 0);
  const Csv csv = read_csv(dir / "t.csv");
  const auto full = rows_of(csv, "FULL");
  REQUIRE(full.size() == 1);
  CHECK(full[0].at(csv.column("end_reason")) == "interrupted");
  CHECK(rows_of(csv, "REF").size() == 8);
  CHECK_THAT(e.out, Contains("1 interrupted"));
}

TEST_CASE("a session killed with SIGKILL is read as interrupted, and the rest of the records tree still reads",
          "[session][records][crash]") {
  vt::TempDir dir;
  const fs::path records = dir / "records";
  reference_session(dir, records, "REF");

  const auto child = vt::spawn_with_input_pipe({VITA_EXE, "run", kPipeline.string(), "--coachee", "KILLED", "--set",
                                                "session.records=\"" + records.string() + "\""});
  const std::string answers = "We cooked dinner together on Friday.\nThe kitchen smelled of basil.\nI laughed a lot.\n";
  REQUIRE(::write(child.input, answers.data(), answers.size()) == static_cast<ssize_t>(answers.size()));
  // Three turns on disk (polled; the bound is for a stuck run), then SIGKILL while the session
  // waits for a fourth answer (the pipe stays open).
  fs::path session;
  for (int i = 0; i < 3000 && (session.empty() || raw_lines(session / "turns.jsonl").size() < 3); ++i) {
    const auto found = sessions_of(records, "KILLED");
    if (!found.empty()) session = found[0];
    ::usleep(20000);
  }
  ::kill(child.pid, SIGKILL);
  int status = 0;
  ::waitpid(child.pid, &status, 0);
  ::close(child.input);
  REQUIRE(!session.empty());
  REQUIRE(WIFSIGNALED(status));
  // The room kept for the end's session.json on a full disk is left behind, and ignored.
  CHECK(fs::file_size(session / ".end-reserve") >= 64 * 1024);
  check_whole_lines(session / "turns.jsonl");
  REQUIRE(raw_lines(session / "turns.jsonl").size() == 3);

  const auto e =
      vita_cli("export " + vt::shell_quote(records.string()) + " --csv " + vt::shell_quote((dir / "t.csv").string()));
  INFO(e.out);
  REQUIRE(e.status == 0);
  CHECK_THAT(e.out, Contains("11 turns from 2 sessions (1 interrupted)"));
  const Csv csv = read_csv(dir / "t.csv");
  const auto killed = rows_of(csv, "KILLED");
  REQUIRE(killed.size() == 3);
  for (const auto& row : killed) CHECK(row.at(csv.column("end_reason")) == "interrupted");
  for (const auto& row : rows_of(csv, "REF")) CHECK(row.at(csv.column("end_reason")) == "completed");

  const auto t = vita_cli("train-policy " + vt::shell_quote(records.string()) + " --out " +
                          vt::shell_quote((dir / "model.json").string()) + " --epochs 2 --quiet");
  INFO(t.out);
  REQUIRE(t.status == 0);
  CHECK_THAT(t.out, Contains("2 session(s), 11 turns") && Contains("ended: completed 1 interrupted 1"));
}

TEST_CASE("readers skip a torn last line of turns.jsonl with a warning, a torn line before others is an error",
          "[session][records][torn]") {
  vt::TempDir dir;
  const fs::path ref = reference_session(dir, dir / "records", "REF");
  const auto lines = raw_lines(ref / "turns.jsonl");
  json meta = vt::read_json(ref / "session.json");
  meta["coachee"] = "TORN";

  // A crash in the middle of writing the ninth line: half of it, no line end.
  const fs::path torn = dir / "torn" / "TORN" / "week1-x";
  fs::create_directories(torn);
  std::ofstream(torn / "session.json", std::ios::binary) << meta.dump(2);
  {
    std::ofstream out(torn / "turns.jsonl", std::ios::binary);
    for (const auto& l : lines) out << l;
    out << lines[3].substr(0, lines[3].size() / 2);
  }
  const fs::path torn_turns = torn / "turns.jsonl";
  auto e =
      vita_cli("export " + vt::shell_quote((dir / "torn").string()) + " " +
               vt::shell_quote((dir / "records").string()) + " --csv " + vt::shell_quote((dir / "t.csv").string()));
  INFO(e.out);
  REQUIRE(e.status == 0);
  CHECK_THAT(e.out, Contains("warning") && Contains(torn_turns.string() + ":9:"));
  const Csv csv = read_csv(dir / "t.csv");
  CHECK(rows_of(csv, "TORN").size() == 8);
  CHECK(rows_of(csv, "REF").size() == 8);

  auto t = vita_cli("train-policy " + vt::shell_quote((dir / "torn").string()) + " --out " +
                    vt::shell_quote((dir / "model.json").string()) + " --epochs 2 --quiet");
  INFO(t.out);
  REQUIRE(t.status == 0);
  CHECK_THAT(t.out, Contains("warning") && Contains(torn_turns.string() + ":9:") && Contains("8 turns"));

  // The same half line with more lines after it: not what a crash leaves, so an error naming it.
  {
    std::ofstream out(torn_turns, std::ios::binary | std::ios::trunc);
    for (std::size_t i = 0; i < lines.size(); ++i) {
      if (i == 5) out << lines[3].substr(0, lines[3].size() / 2) << "\n";
      out << lines[i];
    }
  }
  e = vita_cli("export " + vt::shell_quote((dir / "torn").string()) + " --csv " +
               vt::shell_quote((dir / "t2.csv").string()));
  INFO(e.out);
  CHECK(e.status == 1);
  CHECK_THAT(e.out, Contains(torn_turns.string() + ":6:"));
  t = vita_cli("train-policy " + vt::shell_quote((dir / "torn").string()) + " --out " +
               vt::shell_quote((dir / "model2.json").string()) + " --epochs 2 --quiet");
  INFO(t.out);
  CHECK(t.status == 1);
  CHECK_THAT(t.out, Contains(torn_turns.string() + ":6:"));
  CHECK_FALSE(fs::exists(dir / "model2.json"));
}

TEST_CASE("a disk too full to begin a session leaves no record directory and no temporary file",
          "[session][records][full_disk]") {
  vt::TempDir dir;
  const auto input = dir.write("answers.txt", vt::kEightAnswers);
  // Less than any session.json: nothing of the record can be written.
  const auto r = run_limited(dir / "records", "NONE", input, 64);
  INFO(r.out);
  CHECK(r.status != 0);
  CHECK(sessions_of(dir / "records", "NONE").empty());
  CHECK(files_named_like(dir.path(), ".tmp").empty());
  CHECK_THAT(r.out, Contains("records_unwritable") && Contains("session.json"));
}

// A real full disk: a tmpfs of 1 MiB that the test fills up, to the last byte, once the
// session has written its first turn. Mounting needs root, so Catch runs it only when asked for
// ([.tmpfs]): tests/CMakeLists.txt registers it with ctest, run as root and skipped (not passed)
// otherwise. The RLIMIT_FSIZE tests above cover the same writes unprivileged. What only a
// full disk shows: the end's session.json, a new file, still finds room.
TEST_CASE("a tmpfs that fills up mid-session: whole lines, and the end is still recorded as records_unwritable",
          "[.tmpfs][session][records][full_disk]") {
  vt::TempDir dir;
  const fs::path disk = dir / "disk";
  fs::create_directories(disk);
  const auto m = vt::run_command("mount -t tmpfs -o size=1m tmpfs " + vt::shell_quote(disk.string()));
  INFO(m.out);
  REQUIRE(m.status == 0);
  struct Unmount {
    fs::path at;
    ~Unmount() { vt::run_command("umount " + vt::shell_quote(at.string())); }
  } unmount{disk};
  const fs::path records = disk / "records";
  const auto child = vt::spawn_with_input_pipe({VITA_EXE, "run", kPipeline.string(), "--coachee", "FULL", "--set",
                                                "session.records=\"" + records.string() + "\""});
  auto answer = [&](const std::string& text) {
    REQUIRE(::write(child.input, text.data(), text.size()) == static_cast<ssize_t>(text.size()));
  };
  answer("We cooked dinner together on Friday.\n");
  fs::path session;
  for (int i = 0; i < 3000 && (session.empty() || raw_lines(session / "turns.jsonl").empty()); ++i) {
    const auto found = sessions_of(records, "FULL");
    if (!found.empty()) session = found[0];
    ::usleep(20000);
  }
  REQUIRE(!session.empty());
  {
    std::ofstream fill(disk / "fill", std::ios::binary);
    const std::string block(4096, 'x');
    while (fill.write(block.data(), block.size()) && fill.flush()) {
    }
  }
  answer("The kitchen smelled of basil.\nI laughed a lot.\nWe ate outside.\nIt was warm.\n");
  ::close(child.input);  // the end of the answers ends the session, if the disk has not
  int status = 0;
  ::waitpid(child.pid, &status, 0);
  CHECK(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) != 0);
  check_whole_lines(session / "turns.jsonl");
  CHECK(raw_lines(session / "turns.jsonl").size() < 5);
  const json meta = vt::read_json(session / "session.json");
  CHECK(meta["end_reason"] == "records_unwritable");
  CHECK_THAT(meta.value("end_detail", ""), Contains("turns.jsonl") && Contains(std::strerror(ENOSPC)));
  CHECK(files_named_like(disk, ".tmp").empty());
  CHECK(files_named_like(disk, "-reserve").empty());
}
