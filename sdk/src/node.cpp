#include <vita/node.hpp>
#include <vita/tree_leaf.hpp>

#include <stdexcept>

namespace vita {

Message Node::on_request(Context&, std::string_view service, const Message&) {
  throw std::runtime_error("node does not implement service '" + std::string(service) + "'");
}

std::string_view to_string(CallResult::Status status) {
  switch (status) {
    case CallResult::Status::ok: return "ok";
    case CallResult::Status::timeout: return "timeout";
    case CallResult::Status::remote_error: return "remote_error";
    case CallResult::Status::not_connected: return "not_connected";
    case CallResult::Status::cancelled: return "cancelled";
  }
  return "unknown";
}

std::string_view to_string(Status status) {
  switch (status) {
    case Status::idle: return "IDLE";
    case Status::running: return "RUNNING";
    case Status::success: return "SUCCESS";
    case Status::failure: return "FAILURE";
  }
  return "UNKNOWN";
}

}  // namespace vita
