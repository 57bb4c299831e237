#include "vita_test/fuzz.hpp"

#include <algorithm>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>

#include <fcntl.h>
#include <unistd.h>

#if defined(__SANITIZE_ADDRESS__)
extern "C" void __sanitizer_set_death_callback(void (*callback)(void));
#endif

namespace vita::test::fuzz {

namespace {

// Bytes that decoders treat specially (MessagePack's nil, the 32-bit length forms, ...) and
// the edges of a byte.
constexpr std::uint8_t kInteresting[] = {0x00, 0x01, 0x7f, 0x80, 0xff, 0xc0, 0xc1, 0xc6,
                                         0xdb, 0xdd, 0xdf, 0xd9, 0x9f, 0x8f, 0xbf, 0xcf};

std::size_t pick(std::mt19937_64& rng, std::size_t n) { return n == 0 ? 0 : rng() % n; }

std::uint64_t fnv1a(const std::uint8_t* data, std::size_t n) {
  std::uint64_t h = 1469598103934665603ull;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ data[i]) * 1099511628211ull;
  return h;
}

// The file name for an input: "crash-" and its hash in hex, so one input is kept once.
void crash_name(char* out, const std::uint8_t* data, std::size_t n) {
  const char* digits = "0123456789abcdef";
  std::uint64_t h = fnv1a(data, n);
  std::memcpy(out, "crash-", 6);
  for (int i = 15; i >= 0; --i, h >>= 4) out[6 + i] = digits[h & 0xf];
  std::memcpy(out + 22, ".bin", 5);
}

// What the signal handler reaches: set before each input, read only when the process dies.
const Bytes* g_current = nullptr;
char g_dir[4096] = {};
constexpr int kSignals[] = {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT};

// Async-signal-safe: no allocation, only open/write/close.
void write_current() {
  const Bytes* input = g_current;
  if (!input || !g_dir[0]) return;
  char path[sizeof g_dir + 32];
  const std::size_t dir_len = std::strlen(g_dir);
  std::memcpy(path, g_dir, dir_len);
  path[dir_len] = '/';
  crash_name(path + dir_len + 1, input->data(), input->size());
  const int fd = ::open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) return;
  std::size_t done = 0;
  while (done < input->size()) {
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

}  // namespace

void mutate(Bytes& bytes, std::mt19937_64& rng, std::span<const std::uint8_t> donor, std::size_t max_size) {
  const std::size_t n = bytes.size();
  switch (pick(rng, 7)) {
    case 0:  // flip one bit
      if (n) bytes[pick(rng, n)] ^= static_cast<std::uint8_t>(1u << pick(rng, 8));
      break;
    case 1:  // an interesting byte
      if (n) bytes[pick(rng, n)] = kInteresting[pick(rng, sizeof kInteresting)];
      break;
    case 2: {  // insert 1 to 8 random bytes
      const std::size_t count = 1 + pick(rng, 8);
      const auto at = static_cast<std::ptrdiff_t>(pick(rng, n + 1));
      Bytes extra(count);
      for (auto& b : extra) b = static_cast<std::uint8_t>(rng());
      bytes.insert(bytes.begin() + at, extra.begin(), extra.end());
      break;
    }
    case 3: {  // delete a range of up to 16 bytes
      if (!n) break;
      const std::size_t at = pick(rng, n);
      const std::size_t count = 1 + pick(rng, std::min<std::size_t>(16, n - at));
      bytes.erase(bytes.begin() + static_cast<std::ptrdiff_t>(at),
                  bytes.begin() + static_cast<std::ptrdiff_t>(at + count));
      break;
    }
    case 4: {  // copy a range of the input to another place in it
      if (!n) break;
      const std::size_t from = pick(rng, n);
      const std::size_t count = 1 + pick(rng, std::min<std::size_t>(32, n - from));
      const Bytes range(bytes.begin() + static_cast<std::ptrdiff_t>(from),
                        bytes.begin() + static_cast<std::ptrdiff_t>(from + count));
      bytes.insert(bytes.begin() + static_cast<std::ptrdiff_t>(pick(rng, n + 1)), range.begin(), range.end());
      break;
    }
    case 5: {  // splice: this input's head, the donor's tail
      if (donor.empty()) break;
      bytes.resize(pick(rng, n + 1));
      const std::size_t from = pick(rng, donor.size());
      bytes.insert(bytes.end(), donor.begin() + static_cast<std::ptrdiff_t>(from), donor.end());
      break;
    }
    default:  // truncate
      bytes.resize(pick(rng, n + 1));
  }
  if (bytes.size() > max_size) bytes.resize(max_size);
}

std::uint64_t seed(const char* what) {
  std::uint64_t s;
  if (const char* given = std::getenv("VITA_FUZZ_SEED"); given && *given) {
    s = std::strtoull(given, nullptr, 0);
  } else {
    std::random_device device;
    s = (static_cast<std::uint64_t>(device()) << 32) ^ device();
  }
  std::cerr << "fuzz " << what << ": seed " << s << " (VITA_FUZZ_SEED=" << s << " replays it)\n";
  return s;
}

std::chrono::seconds budget(std::chrono::seconds fallback) {
  if (const char* given = std::getenv("VITA_FUZZ_SECONDS"); given && *given)
    return std::chrono::seconds(std::strtoll(given, nullptr, 10));
  return fallback;
}

std::vector<Bytes> regressions(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind("crash-", 0) == 0 && e.path().extension() == ".bin") files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<Bytes> inputs;
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    inputs.emplace_back(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return inputs;
}

CrashKeeper::CrashKeeper(const std::filesystem::path& dir) : dir_(dir) {
  std::filesystem::create_directories(dir_);
  const std::string text = dir_.string();
  std::snprintf(g_dir, sizeof g_dir, "%s", text.c_str());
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
  g_dir[0] = 0;
}

void CrashKeeper::set(const Bytes& input) { g_current = &input; }

std::filesystem::path CrashKeeper::keep(const Bytes& input) const {
  char name[32];
  crash_name(name, input.data(), input.size());
  const auto path = dir_ / name;
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(input.data()),
                                              static_cast<std::streamsize>(input.size()));
  return path;
}

}  // namespace vita::test::fuzz
