// Socket addresses for one run of a pipeline. inproc names are unique per run, so several
// runtimes can share a process (tests); ipc sockets live in a private directory,
// vita-<pid>-<n> under $XDG_RUNTIME_DIR or /tmp, removed at the end, and removed by the next
// ipc run once <pid> is gone (after a kill -9); tcp binds to an ephemeral port on the
// configured host (127.0.0.1 by default), with every socket made a CurveZMQ server or client
// of the run's BusGuard.
#pragma once

#include "runtime/bus_guard.hpp"

#include <vita/core/pipeline_spec.hpp>

#include <zmq.hpp>

#include <filesystem>
#include <string>

namespace vita::core::rt {

class Endpoints {
 public:
  // `guard` is required for tcp and must outlive this.
  Endpoints(Transport transport, std::string tcp_host, BusGuard* guard = nullptr);
  ~Endpoints();
  Endpoints(const Endpoints&) = delete;
  Endpoints& operator=(const Endpoints&) = delete;

  // Binds `socket` for (owner, name) and returns the address peers connect to.
  std::string bind(zmq::socket_t& socket, const std::string& owner, const std::string& name);
  // Connects `socket` to an address bind() returned.
  void connect(zmq::socket_t& socket, const std::string& address);
  // inproc is always used for the runtime's own control sockets.
  std::string control_address(const std::string& owner) const;

 private:
  Transport transport_;
  std::string tcp_host_;
  BusGuard* guard_;
  std::string run_tag_;
  std::filesystem::path ipc_dir_;
  int ipc_count_ = 0;
};

}  // namespace vita::core::rt
