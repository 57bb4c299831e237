#include "runtime/endpoints.hpp"

#include <sys/stat.h>
#include <unistd.h>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <stdexcept>
#include <system_error>

namespace vita::core::rt {

namespace {
std::string next_run_tag() {
  static std::atomic<int> counter{0};
  return std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
}

// The pid in an ipc directory's name, vita-<pid>-<n> (0 for any other name).
pid_t pid_of_ipc_dir(const std::string& name) {
  if (name.rfind("vita-", 0) != 0) return 0;
  const auto dash = name.find('-', 5);
  if (dash == std::string::npos || dash == 5 || dash + 1 == name.size()) return 0;
  const std::string pid = name.substr(5, dash - 5), n = name.substr(dash + 1);
  if (pid.find_first_not_of("0123456789") != std::string::npos ||
      n.find_first_not_of("0123456789") != std::string::npos || pid.size() > 9)
    return 0;
  return static_cast<pid_t>(std::stol(pid));
}

// A run killed with SIGKILL leaves its directory behind. One is stale when the process that
// made it is gone (ESRCH); a live run's, or another user's (EPERM), stays.
void remove_stale_ipc_dirs(const std::filesystem::path& base) {
  std::error_code ec;
  for (auto it = std::filesystem::directory_iterator(base, ec); !ec && it != std::filesystem::directory_iterator();
       it.increment(ec)) {
    const pid_t pid = pid_of_ipc_dir(it->path().filename().string());
    if (pid <= 0 || pid == ::getpid() || !it->is_directory(ec) || it->is_symlink(ec)) continue;
    if (::kill(pid, 0) == -1 && errno == ESRCH) {
      std::error_code ignored;
      std::filesystem::remove_all(it->path(), ignored);
    }
  }
}
}  // namespace

Endpoints::Endpoints(Transport transport, std::string tcp_host, BusGuard* guard)
    : transport_(transport), tcp_host_(std::move(tcp_host)), guard_(guard), run_tag_(next_run_tag()) {
  if (transport_ == Transport::tcp && !guard_) throw std::logic_error("tcp endpoints need a BusGuard");
  if (transport_ == Transport::ipc) {
    // Unix socket paths are limited to ~107 bytes, so the directory name stays short.
    const char* runtime_dir = std::getenv("XDG_RUNTIME_DIR");
    std::filesystem::path base = runtime_dir && *runtime_dir ? runtime_dir : "/tmp";
    remove_stale_ipc_dirs(base);
    // Made here, never reused: a name that exists already (another user's, a symlink, a
    // directory left by a reused pid) is skipped for the next, so no one can have prepared it.
    for (int attempt = 0;; ++attempt) {
      ipc_dir_ = base / ("vita-" + run_tag_);
      if (::mkdir(ipc_dir_.c_str(), 0700) == 0) break;
      const int err = errno;
      if (err != EEXIST || attempt == 100) {
        const std::string what = ipc_dir_.string();
        ipc_dir_.clear();
        throw std::system_error(err, std::generic_category(), "cannot make the ipc socket directory " + what);
      }
      run_tag_ = next_run_tag();
    }
    // Connecting to a Unix socket needs write access to its file, which the umask may give
    // others: the directory keeps every other user out (the run's own keep ipc sockets
    // unguarded otherwise; docs/architecture.md, "Who can reach the bus").
    std::filesystem::permissions(ipc_dir_, std::filesystem::perms::owner_all, std::filesystem::perm_options::replace);
  }
}

Endpoints::~Endpoints() {
  if (!ipc_dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(ipc_dir_, ec);
  }
}

std::string Endpoints::bind(zmq::socket_t& socket, const std::string& owner, const std::string& name) {
  switch (transport_) {
    case Transport::inproc: {
      const std::string address = "inproc://vita-" + run_tag_ + "/" + owner + "/" + name;
      socket.bind(address);
      return address;
    }
    case Transport::ipc: {
      const std::string address = "ipc://" + (ipc_dir_ / std::to_string(ipc_count_++)).string();
      socket.bind(address);
      return address;
    }
    case Transport::tcp: {
      guard_->serve(socket);
      socket.bind("tcp://" + tcp_host_ + ":*");
      return socket.get(zmq::sockopt::last_endpoint);
    }
  }
  throw std::logic_error("unknown transport");
}

void Endpoints::connect(zmq::socket_t& socket, const std::string& address) {
  if (transport_ == Transport::tcp) guard_->join(socket);
  socket.connect(address);
}

std::string Endpoints::control_address(const std::string& owner) const {
  return "inproc://vita-" + run_tag_ + "/control/" + owner;
}

}  // namespace vita::core::rt
