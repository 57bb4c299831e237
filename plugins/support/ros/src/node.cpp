#include <vita_ros/node.hpp>

#include <ros/xmlrpc_manager.h>

#include <algorithm>
#include <condition_variable>
#include <cstdlib>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>
#include <vector>

namespace vita::ros {

namespace {

std::int64_t wall_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string seconds_text(double s) {
  std::ostringstream out;
  out << s;
  return out.str();
}

class ProcessNode final : public Node {
 public:
  ProcessNode(const MasterOptions& options, std::string uri) : options_(options), uri_(std::move(uri)) {
    ::ros::M_string remappings{{"__master", uri_}};
    if (!options_.ip.empty()) remappings["__ip"] = options_.ip;
    // The host handles SIGINT and stops every node in order; roscpp's own handler would shut
    // the ROS side down under the plugins' feet. Anonymous, so that two vita processes on one
    // master (two labs' laptops, a test beside a lab's run) do not evict each other.
    ::ros::init(remappings, "vita", ::ros::init_options::NoSigintHandler | ::ros::init_options::AnonymousName);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(options_.wait_s);
    while (!::ros::master::check()) {
      if (std::chrono::steady_clock::now() >= deadline)
        throw MasterUnreachable("no ROS master answers at " + uri_ + " (waited " + seconds_text(options_.wait_s) +
                                " s): is roscore running there, and do master_uri / $ROS_MASTER_URI name it?");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    // Registering a publisher or subscriber retries a master that went away; bounded, so that a
    // plugin starting while the master is down fails instead of hanging its node.
    ::ros::master::setRetryTimeout(::ros::WallDuration(std::max(options_.wait_s, 0.1)));
    ::ros::start();
    handle_ = std::make_unique<::ros::NodeHandle>();
    spinner_ = std::make_unique<::ros::AsyncSpinner>(2);
    spinner_->start();
    watchdog_ = std::thread([this] { watch_master(); });
  }

  ~ProcessNode() override {
    {
      std::lock_guard lock(watch_mutex_);
      stopping_ = true;
    }
    watch_wake_.notify_all();
    if (watchdog_.joinable()) watchdog_.join();
    spinner_->stop();
    spinner_.reset();
    handle_.reset();
    ::ros::shutdown();
  }

  ::ros::NodeHandle& handle() override { return *handle_; }
  const std::string& master_uri() const override { return uri_; }
  bool master_up() const override { return up_; }

  int listen(std::function<void(const MasterChange&)> listener) override {
    std::lock_guard lock(listeners_mutex_);
    listeners_[++last_listener_] = std::move(listener);
    return last_listener_;
  }
  void unlisten(int id) override {
    std::lock_guard lock(listeners_mutex_);  // waits for a listener running now
    listeners_.erase(id);
  }

 protected:
  void keep_registered(const std::string& topic, const std::string& datatype) override {
    std::lock_guard lock(registered_mutex_);
    registered_[topic] = datatype;
  }

 private:
  void watch_master() {
    auto lost_at = std::chrono::steady_clock::now();
    std::unique_lock lock(watch_mutex_);
    while (!stopping_) {
      watch_wake_.wait_for(lock, std::chrono::duration<double>(options_.check_interval_s));
      if (stopping_) break;
      lock.unlock();
      const bool up = ::ros::master::check();
      if (up != up_) {
        MasterChange change;
        change.up = up;
        change.master_uri = uri_;
        change.wall_ns = wall_now_ns();
        if (up) {
          change.down_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - lost_at).count();
          register_again();
        } else {
          lost_at = std::chrono::steady_clock::now();
        }
        up_ = up;
        std::lock_guard listeners_lock(listeners_mutex_);
        for (auto& [id, listener] : listeners_) listener(change);
      }
      lock.lock();
    }
  }

  // A restarted master knows none of this node's publishers. Connections made before stay up
  // (they are between the nodes), but a subscriber that registers with the new master would
  // find no publisher: register each again, as roscpp did when it was advertised.
  void register_again() {
    ::ros::V_string advertised;
    ::ros::this_node::getAdvertisedTopics(advertised);
    std::map<std::string, std::string> topics;
    {
      std::lock_guard lock(registered_mutex_);
      topics = registered_;
    }
    topics.emplace("/rosout", "rosgraph_msgs/Log");
    for (const auto& [topic, datatype] : topics) {
      if (std::find(advertised.begin(), advertised.end(), topic) == advertised.end()) continue;
      XmlRpc::XmlRpcValue args, result, payload;
      args[0] = ::ros::this_node::getName();
      args[1] = topic;
      args[2] = datatype;
      args[3] = ::ros::XMLRPCManager::instance()->getServerURI();
      if (!::ros::master::execute("registerPublisher", args, result, payload, false))
        ROS_WARN("vita: could not register %s again with the master at %s", topic.c_str(), uri_.c_str());
    }
  }

  MasterOptions options_;
  std::string uri_;
  std::unique_ptr<::ros::NodeHandle> handle_;
  std::unique_ptr<::ros::AsyncSpinner> spinner_;
  std::atomic<bool> up_{true};

  std::thread watchdog_;
  std::mutex watch_mutex_;
  std::condition_variable watch_wake_;
  bool stopping_ = false;

  std::mutex listeners_mutex_;
  std::map<int, std::function<void(const MasterChange&)>> listeners_;
  int last_listener_ = 0;

  std::mutex registered_mutex_;
  std::map<std::string, std::string> registered_;
};

std::mutex g_join_mutex;
std::weak_ptr<ProcessNode> g_node;

}  // namespace

std::string resolve_master_uri(const std::string& param) {
  if (!param.empty()) return param;
  if (const char* env = std::getenv("ROS_MASTER_URI"); env && *env) return env;
  return "http://localhost:11311";
}

std::shared_ptr<Node> Node::join(const MasterOptions& options) {
  std::lock_guard lock(g_join_mutex);
  const std::string uri = resolve_master_uri(options.master_uri);
  if (auto node = g_node.lock()) {
    if (node->master_uri() != uri)
      throw std::runtime_error("this vita process's ROS node already talks to the master at " + node->master_uri() +
                               ", not " + uri + ": one master per process");
    return node;
  }
  auto node = std::make_shared<ProcessNode>(options, uri);
  g_node = node;
  return node;
}

}  // namespace vita::ros
