#include "robot_link.hpp"

#include <qt_gesture_controller/gesture_list.h>
#include <qt_robot_interface/audio_play.h>
#include <qt_robot_interface/behavior_talk_text.h>
#include <qt_robot_interface/speech_config.h>
#include <qt_robot_interface/speech_say.h>
#include <std_msgs/String.h>

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>

namespace qtrobot {

struct RobotLink::Impl {
  vita::ros::Node& node;
  ros::Publisher emotion, gesture;
  std::mutex clients_mutex;
  std::map<std::string, ros::ServiceClient> clients;  // persistent: one connection per service
  ros::ServiceClient calling;                         // the client of the speak() in progress
  std::atomic<bool> interrupted{false};

  explicit Impl(vita::ros::Node& n) : node(n) {}

  template <class Srv>
  ros::ServiceClient client(const std::string& service) {
    std::lock_guard lock(clients_mutex);
    auto found = clients.find(service);
    if (found == clients.end() || !found->second.isValid())
      found = clients.insert_or_assign(service, node.handle().serviceClient<Srv>(service, true)).first;
    calling = found->second;
    return found->second;
  }

  void forget(const std::string& service) {
    std::lock_guard lock(clients_mutex);
    clients.erase(service);
  }

  // One call of `service` with `srv`'s request, until the robot answers.
  template <class Srv>
  CallResult call(const std::string& service, Srv& srv) {
    interrupted = false;
    ros::ServiceClient c = client<Srv>(service);
    const bool answered = c.call(srv);
    if (interrupted) {
      forget(service);
      return CallResult::interrupted;
    }
    if (!answered) {
      forget(service);  // a broken connection: look the service up again next time
      return CallResult::failed;
    }
    return srv.response.status ? CallResult::said : CallResult::refused;
  }

  template <class Srv>
  CallResult speak(const std::string& service, const std::string& text) {
    Srv srv;
    srv.request.message = text;
    return call(service, srv);
  }
};

RobotLink::RobotLink(vita::ros::Node& node) : impl_(std::make_unique<Impl>(node)) {
  impl_->emotion = node.advertise<std_msgs::String>(kEmotionTopic, 10);
  impl_->gesture = node.advertise<std_msgs::String>(kGestureTopic, 10);
}

RobotLink::~RobotLink() { shutdown(); }

void RobotLink::show_emotion(const std::string& qt_name) {
  std_msgs::String msg;
  msg.data = qt_name;
  impl_->emotion.publish(msg);
}

void RobotLink::play_gesture(const std::string& qt_name) {
  std_msgs::String msg;
  msg.data = qt_name;
  impl_->gesture.publish(msg);
}

bool RobotLink::topics_connected() const {
  return impl_->emotion.getNumSubscribers() > 0 && impl_->gesture.getNumSubscribers() > 0;
}

bool RobotLink::service_exists(const std::string& service) const { return ros::service::exists(service, false); }

CallResult RobotLink::speak(const std::string& service, const std::string& text) {
  if (service == kSay) return impl_->speak<qt_robot_interface::speech_say>(service, text);
  return impl_->speak<qt_robot_interface::behavior_talk_text>(service, text);
}

CallResult RobotLink::play_audio(const std::string& filename, const std::string& filepath) {
  qt_robot_interface::audio_play srv;
  srv.request.filename = filename;
  srv.request.filepath = filepath;
  return impl_->call(kAudioPlay, srv);
}

void RobotLink::interrupt() {
  std::lock_guard lock(impl_->clients_mutex);
  impl_->interrupted = true;
  impl_->calling.shutdown();
}

bool RobotLink::configure_speech(const std::string& language, int pitch, int speed) {
  qt_robot_interface::speech_config srv;
  srv.request.language = language;
  srv.request.pitch = static_cast<std::int16_t>(pitch);
  srv.request.speed = static_cast<std::int16_t>(speed);
  return ros::service::call(kSpeechConfig, srv) && srv.response.status;
}

std::optional<std::vector<std::string>> RobotLink::gesture_list() {
  qt_gesture_controller::gesture_list srv;
  if (!ros::service::exists(kGestureList, false) || !ros::service::call(kGestureList, srv)) return std::nullopt;
  return srv.response.gestures;
}

void RobotLink::shutdown() {
  std::lock_guard lock(impl_->clients_mutex);
  impl_->clients.clear();
  impl_->calling = ros::ServiceClient();
  impl_->emotion.shutdown();
  impl_->gesture.shutdown();
}

}  // namespace qtrobot
