#include <vita_test/fuzz.hpp>

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>

namespace vita::test::fuzz {

namespace {

std::uint64_t env_number(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 0);
  return end && *end == '\0' ? n : fallback;
}

// Bytes that change the structure of text formats rather than one value.
constexpr char kInteresting[] = {'[', ']', '{', '}', '"', '\'', '.', '=', ',', '\n', '#', '\\',
                                 '\0', '\x7f', '\xff', '\xc3', ' ', '0', '9', '-', '+', 'e', ':', '/'};

char random_byte(Rng& rng) {
  if (pick(rng, 0, 2) == 0) return static_cast<char>(pick(rng, 0, 255));
  return kInteresting[pick(rng, 0, sizeof kInteresting - 1)];
}

}  // namespace

std::uint64_t seed(std::uint64_t fallback) { return env_number("VITA_FUZZ_SEED", fallback); }

std::size_t iterations(std::size_t fallback) {
  return static_cast<std::size_t>(env_number("VITA_FUZZ_ITERATIONS", fallback));
}

std::size_t pick(Rng& rng, std::size_t lo, std::size_t hi) {
  return std::uniform_int_distribution<std::size_t>(lo, hi)(rng);
}

void mutate(std::string& bytes, Rng& rng, const std::string& donor) {
  const std::size_t size = bytes.size();
  auto at = [&] { return size ? pick(rng, 0, size - 1) : 0; };
  auto span = [&](std::size_t from, std::size_t total) {
    return total > from ? pick(rng, 1, std::min<std::size_t>(total - from, 64)) : 0;
  };
  switch (pick(rng, 0, 6)) {
    case 0:  // flip a bit
      if (size) bytes[at()] ^= static_cast<char>(1u << pick(rng, 0, 7));
      break;
    case 1: {  // insert a few bytes
      const std::size_t pos = size ? pick(rng, 0, size) : 0;
      std::string ins(pick(rng, 1, 8), '\0');
      for (auto& c : ins) c = random_byte(rng);
      bytes.insert(pos, ins);
      break;
    }
    case 2: {  // delete a span
      if (!size) break;
      const std::size_t pos = at();
      bytes.erase(pos, span(pos, size));
      break;
    }
    case 3: {  // overwrite a byte
      if (size) bytes[at()] = random_byte(rng);
      break;
    }
    case 4: {  // splice in a span of the donor (or of itself)
      const std::string& from = donor.empty() ? bytes : donor;
      if (from.empty()) break;
      const std::size_t src = pick(rng, 0, from.size() - 1);
      const std::string piece = from.substr(src, span(src, from.size()));
      bytes.insert(size ? pick(rng, 0, size) : 0, piece);
      break;
    }
    case 5: {  // duplicate a span in place
      if (!size) break;
      const std::size_t pos = at();
      const std::string piece = bytes.substr(pos, span(pos, size));
      bytes.insert(pos, piece);
      break;
    }
    case 6:  // truncate
      if (size) bytes.resize(at());
      break;
  }
}

void mutate_some(std::string& bytes, Rng& rng, const std::string& donor, int count) {
  const int n = count > 0 ? count : static_cast<int>(pick(rng, 1, 4));
  for (int i = 0; i < n; ++i) mutate(bytes, rng, donor);
}

std::string Outcome::describe() const {
  switch (kind) {
    case Kind::passed: return "passed";
    case Kind::failed: return "failed (exit " + std::to_string(code) + "): " + detail;
    case Kind::crashed: return "crashed with signal " + std::to_string(code) + " (" + strsignal(code) + ")" +
                               (detail.empty() ? "" : ": " + detail);
    case Kind::hung: return "hung (killed after the timeout)";
  }
  return "?";
}

Outcome run_isolated(const std::function<int(std::string& report)>& check, unsigned timeout_s) {
  int fds[2];
  if (::pipe(fds) != 0) return Outcome{Outcome::Kind::failed, -1, "pipe failed"};
  const pid_t pid = ::fork();
  if (pid < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return Outcome{Outcome::Kind::failed, -1, "fork failed"};
  }
  if (pid == 0) {
    ::close(fds[0]);
    ::alarm(timeout_s);  // SIGALRM's default action ends the child; the parent calls it a hang
    std::string report;
    int code = 0;
    try {
      code = check(report);
    } catch (const std::exception& e) {
      report = std::string("unexpected exception: ") + e.what();
      code = 97;
    } catch (...) {
      report = "unexpected exception of a non-standard type";
      code = 98;
    }
    for (std::size_t off = 0; off < report.size();) {
      const ssize_t n = ::write(fds[1], report.data() + off, report.size() - off);
      if (n <= 0) break;
      off += static_cast<std::size_t>(n);
    }
    // No exit handlers or static destructors of the parent's state in the child.
    ::_exit(code);
  }
  ::close(fds[1]);
  std::string detail;
  char buf[4096];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) detail.append(buf, static_cast<std::size_t>(n));
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) {
    if (WTERMSIG(status) == SIGALRM) return Outcome{Outcome::Kind::hung, SIGALRM, detail};
    return Outcome{Outcome::Kind::crashed, WTERMSIG(status), detail};
  }
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return Outcome{code == 0 ? Outcome::Kind::passed : Outcome::Kind::failed, code, detail};
}

std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, const std::string& bytes,
                           const std::string& ext) {
  // FNV-1a: stable across runs and standard libraries, unlike std::hash.
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
  std::ostringstream name;
  name << prefix << "-" << std::hex << h << ext;
  std::filesystem::create_directories(dir);
  const auto file = dir / name.str();
  write_file(file, bytes);
  return file;
}

std::vector<std::filesystem::path> kept(const std::filesystem::path& dir, const std::string& prefix) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().filename().string().rfind(prefix, 0) == 0) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void write_file(const std::filesystem::path& file, const std::string& bytes) {
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
}

}  // namespace vita::test::fuzz
