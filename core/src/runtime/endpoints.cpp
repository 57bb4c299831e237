#include "runtime/endpoints.hpp"

#include <atomic>
#include <stdexcept>
#include <system_error>
#include <unistd.h>

namespace vita::core::rt {

namespace {
std::string next_run_tag() {
  static std::atomic<int> counter{0};
  return std::to_string(::getpid()) + "-" + std::to_string(counter.fetch_add(1));
}
}  // namespace

Endpoints::Endpoints(Transport transport, std::string tcp_host, BusGuard* guard)
    : transport_(transport), tcp_host_(std::move(tcp_host)), guard_(guard), run_tag_(next_run_tag()) {
  if (transport_ == Transport::tcp && !guard_) throw std::logic_error("tcp endpoints need a BusGuard");
  if (transport_ == Transport::ipc) {
    // Unix socket paths are limited to ~107 bytes, so the directory name stays short.
    const char* runtime_dir = std::getenv("XDG_RUNTIME_DIR");
    std::filesystem::path base = runtime_dir && *runtime_dir ? runtime_dir : "/tmp";
    ipc_dir_ = base / ("vita-" + run_tag_);
    std::filesystem::create_directories(ipc_dir_);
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
