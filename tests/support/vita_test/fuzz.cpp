#include <vita_test/fuzz.hpp>

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>

#if defined(__SANITIZE_ADDRESS__)
extern "C" void __sanitizer_set_death_callback(void (*callback)(void));
#endif

namespace vita::test::fuzz {

namespace {

std::uint64_t env_number(const char* name, std::uint64_t fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 0);
  return end && *end == '\0' ? n : fallback;
}

// Bytes that change the structure of an input rather than one value: those of text formats,
// then MessagePack's nil, reserved byte, 32-bit length forms and fixmap/fixarray edges.
constexpr unsigned char kInteresting[] = {'[',  ']',  '{',  '}',  '"',  '\'', '.',  '=',  ',',  '\n', '#',  '\\', ' ',
                                          '0',  '9',  '-',  '+',  'e',  ':',  '/',  0x00, 0x01, 0x7f, 0x80, 0xff, 0xc3,
                                          0xc0, 0xc1, 0xc6, 0xdb, 0xdd, 0xdf, 0xd9, 0x9f, 0x8f, 0xbf, 0xcf};

unsigned char random_byte(Rng& rng) {
  if (pick(rng, 0, 2) == 0) return static_cast<unsigned char>(pick(rng, 0, 255));
  return kInteresting[pick(rng, 0, sizeof kInteresting - 1)];
}

// One implementation for text and binary inputs: Buf is std::string or Bytes.
template <class Buf, class Donor>
void mutate_buffer(Buf& bytes, Rng& rng, const Donor& donor) {
  using T = typename Buf::value_type;
  const std::size_t size = bytes.size();
  auto at = [&] { return size ? pick(rng, 0, size - 1) : 0; };
  auto span = [&](std::size_t from, std::size_t total) {
    return total > from ? pick(rng, 1, std::min<std::size_t>(total - from, 64)) : 0;
  };
  auto it = [&](std::size_t i) { return bytes.begin() + static_cast<std::ptrdiff_t>(i); };
  switch (pick(rng, 0, 6)) {
    case 0:  // flip a bit
      if (size) bytes[at()] ^= static_cast<T>(1u << pick(rng, 0, 7));
      break;
    case 1: {  // insert a few bytes
      Buf ins(pick(rng, 1, 8), T{});
      for (auto& c : ins) c = static_cast<T>(random_byte(rng));
      bytes.insert(it(size ? pick(rng, 0, size) : 0), ins.begin(), ins.end());
      break;
    }
    case 2: {  // delete a span
      if (!size) break;
      const std::size_t pos = at();
      bytes.erase(it(pos), it(pos + span(pos, size)));
      break;
    }
    case 3:  // overwrite a byte
      if (size) bytes[at()] = static_cast<T>(random_byte(rng));
      break;
    case 4: {  // splice in a span of the donor (or of itself)
      const Buf from = donor.empty() ? bytes : Buf(donor.begin(), donor.end());
      if (from.empty()) break;
      const std::size_t src = pick(rng, 0, from.size() - 1);
      const std::size_t n = span(src, from.size());
      const auto first = from.begin() + static_cast<std::ptrdiff_t>(src);
      bytes.insert(it(size ? pick(rng, 0, size) : 0), first, first + static_cast<std::ptrdiff_t>(n));
      break;
    }
    case 5: {  // duplicate a span in place
      if (!size) break;
      const std::size_t pos = at();
      const Buf piece(it(pos), it(pos + span(pos, size)));
      bytes.insert(it(pos), piece.begin(), piece.end());
      break;
    }
    case 6:  // truncate
      if (size) bytes.resize(at());
      break;
  }
}

std::string hashed_name(const std::string& prefix, const unsigned char* data, std::size_t n, const std::string& ext) {
  // FNV-1a: stable across runs and standard libraries, unlike std::hash.
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ data[i]) * 1099511628211ull;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return prefix + "-" + hex + ext;
}

// What the fatal-signal handler reaches: the name is made before each input, so that the
// handler itself only opens, writes and closes (async-signal-safe).
const Bytes* g_current = nullptr;
char g_path[4096 + 64] = {};
constexpr int kSignals[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};

void write_current() {
  const Bytes* input = g_current;
  if (!input || !g_path[0]) return;
  const int fd = ::open(g_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) return;
  for (std::size_t done = 0; done < input->size();) {
    const ssize_t n = ::write(fd, input->data() + done, input->size() - done);
    if (n <= 0) break;
    done += static_cast<std::size_t>(n);
  }
  ::close(fd);
  const char note[] = "fuzz: the input that crashed was written to the regression files\n";
  (void)!::write(2, note, sizeof note - 1);
}

void on_fatal_signal(int sig) {
  write_current();
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

std::string g_dir;

}  // namespace

std::uint64_t seed(std::uint64_t fallback) { return env_number("VITA_FUZZ_SEED", fallback); }

std::size_t iterations(std::size_t fallback) {
  return static_cast<std::size_t>(env_number("VITA_FUZZ_ITERATIONS", fallback));
}

std::size_t pick(Rng& rng, std::size_t lo, std::size_t hi) {
  return std::uniform_int_distribution<std::size_t>(lo, hi)(rng);
}

void mutate(std::string& bytes, Rng& rng, const std::string& donor) { mutate_buffer(bytes, rng, donor); }

void mutate(Bytes& bytes, Rng& rng, std::span<const std::uint8_t> donor, std::size_t max_size) {
  mutate_buffer(bytes, rng, donor);
  if (bytes.size() > max_size) bytes.resize(max_size);
}

void mutate_some(std::string& bytes, Rng& rng, const std::string& donor, int count) {
  const int n = count > 0 ? count : static_cast<int>(pick(rng, 1, 4));
  for (int i = 0; i < n; ++i) mutate(bytes, rng, donor);
}

std::string Outcome::describe() const {
  switch (kind) {
    case Kind::passed: return "passed";
    case Kind::failed: return "failed (exit " + std::to_string(code) + "): " + detail;
    case Kind::crashed:
      return "crashed with signal " + std::to_string(code) + " (" + strsignal(code) + ")" +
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

std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, std::string_view bytes,
                           const std::string& ext) {
  std::filesystem::create_directories(dir);
  const auto file = dir / hashed_name(prefix, reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), ext);
  write_file(file, bytes);
  return file;
}

std::filesystem::path keep(const std::filesystem::path& dir, const std::string& prefix, const Bytes& bytes,
                           const std::string& ext) {
  return keep(dir, prefix, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()), ext);
}

std::vector<std::filesystem::path> kept(const std::filesystem::path& dir, const std::string& prefix) {
  std::vector<std::filesystem::path> out;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().filename().string().rfind(prefix, 0) == 0) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

std::string deeply_nested_toml(Nesting how, std::size_t levels) {
  std::string path;
  for (std::size_t i = 0; i < levels; ++i) path += i ? ".a" : "a";
  switch (how) {
    case Nesting::dotted_keys: return path + " = 1\n";
    case Nesting::headers: return "[" + path + "]\nx = 1\n";
    case Nesting::inline_arrays: break;
  }
  return "v = " + std::string(levels, '[') + "1" + std::string(levels, ']') + "\n";
}

const char* name_of(Nesting how) {
  static const char* const kNames[] = {"dotted keys", "[a.a.a] headers", "inline arrays"};  // in enum order
  return kNames[static_cast<std::size_t>(how)];
}

std::string padded_toml(std::size_t bytes) {
  const std::string line = "# " + std::string(1021, 'x') + "\n";
  std::string out;
  out.reserve(bytes + line.size());
  while (out.size() < bytes) out += line;
  return out;
}

std::string read_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

Bytes read_bytes(const std::filesystem::path& file) {
  const std::string text = read_file(file);
  return Bytes(text.begin(), text.end());
}

void write_file(const std::filesystem::path& file, std::string_view bytes) {
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
}

CrashKeeper::CrashKeeper(const std::filesystem::path& dir) : dir_(dir) {
  std::filesystem::create_directories(dir_);
  g_dir = dir_.string();
  for (const int sig : kSignals) std::signal(sig, on_fatal_signal);
#if defined(__SANITIZE_ADDRESS__)
  __sanitizer_set_death_callback(write_current);
#endif
}

CrashKeeper::~CrashKeeper() {
  for (const int sig : kSignals) std::signal(sig, SIG_DFL);
#if defined(__SANITIZE_ADDRESS__)
  __sanitizer_set_death_callback(nullptr);
#endif
  g_current = nullptr;
  g_path[0] = 0;
}

void CrashKeeper::set(const Bytes& input) {
  // The name is made here, outside the signal handler, which may not allocate.
  const std::string path = g_dir + "/" + hashed_name("crash", input.data(), input.size(), ".bin");
  std::snprintf(g_path, sizeof g_path, "%s", path.c_str());
  g_current = &input;
}

std::filesystem::path CrashKeeper::keep(const Bytes& input) const { return fuzz::keep(dir_, "crash", input, ".bin"); }

}  // namespace vita::test::fuzz
