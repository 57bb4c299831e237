// The one roscpp node of a vita process, shared by every ROS plugin in it.
//
// roscpp keeps its node in process-wide state (ros::init may name one node per process), so
// plugins cannot each own one: the first plugin to join starts it (ros::init without roscpp's
// SIGINT handler, since the host owns signals; the master's URI and this PC's address from the
// plugin's params), waits for the master at most `wait_s`, and starts one async spinner; the
// last to leave shuts it down. A watchdog checks the master every `check_interval_s`: a lost
// master and a master that came back are reported to every listener, and a master that came
// back (a restarted roscore knows no node) gets this node's publishers registered again.
//
// vita_ros is a shared library, unlike the other support libraries: a static copy in each
// plugin would give each plugin its own "first to join".
#pragma once

#include <ros/ros.h>

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

namespace vita::ros {

struct MasterOptions {
  std::string master_uri;  // "" : $ROS_MASTER_URI, else roscpp's default http://localhost:11311
  std::string ip;          // ROS_IP, the address other nodes reach this one at; "" : $ROS_IP or roscpp's guess
  double wait_s = 10.0;    // how long to wait for the master when the node starts
  double check_interval_s = 0.5;
};

// The master did not answer in time; what() names the URI and the wait.
class MasterUnreachable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// One change of the master's state, as the watchdog saw it.
struct MasterChange {
  bool up = false;  // false: the master stopped answering; true: it answers again
  std::string master_uri;
  double down_s = 0.0;       // with up: how long it was away
  std::int64_t wall_ns = 0;  // when the watchdog saw it
};

// The master URI a plugin's `master_uri` param stands for ("" : $ROS_MASTER_URI or the default).
std::string resolve_master_uri(const std::string& param);

class Node {
 public:
  // Joins the process's node, starting it when no plugin has yet. Throws MasterUnreachable when
  // the master does not answer within options.wait_s, and std::runtime_error when the node
  // already talks to another master (one master per process).
  static std::shared_ptr<Node> join(const MasterOptions& options);

  virtual ~Node() = default;
  virtual ::ros::NodeHandle& handle() = 0;
  virtual const std::string& master_uri() const = 0;
  virtual bool master_up() const = 0;

  // A publisher that is registered again with a master that comes back.
  template <class M>
  ::ros::Publisher advertise(const std::string& topic, std::uint32_t queue) {
    auto publisher = handle().advertise<M>(topic, queue);
    keep_registered(publisher.getTopic(), ::ros::message_traits::datatype<M>());
    return publisher;
  }

  // `listener` runs on the watchdog's thread at each change (for a master that came back,
  // after the publishers are registered again). Returns the id for unlisten().
  virtual int listen(std::function<void(const MasterChange&)> listener) = 0;
  virtual void unlisten(int id) = 0;

 protected:
  virtual void keep_registered(const std::string& topic, const std::string& datatype) = 0;
};

}  // namespace vita::ros
