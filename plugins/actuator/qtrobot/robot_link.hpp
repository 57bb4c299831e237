// The QTrobot's topics and services, behind an interface free of ROS message types.
//
// ROS 1's message headers (std_msgs, the gencpp output, roscpp's serializers) use
// std::allocator<T>::rebind, which C++20 removed; robot_link.cpp is therefore compiled as
// C++17 and is the only file of the plugin that instantiates a ROS message. The node
// (qtrobot.cpp) is C++20, as the SDK is, and sees only this class.
#pragma once

#include <vita_ros/node.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace qtrobot {

inline constexpr const char* kTalkText = "/qt_robot/behavior/talkText";
inline constexpr const char* kSay = "/qt_robot/speech/say";
inline constexpr const char* kAudioPlay = "/qt_robot/audio/play";
inline constexpr const char* kSpeechConfig = "/qt_robot/speech/config";
inline constexpr const char* kGestureList = "/qt_gesture_controller/gesture_list";
inline constexpr const char* kEmotionTopic = "/qt_robot/emotion/show";
inline constexpr const char* kGestureTopic = "/qt_robot/gesture/play";

// timed_out is the node's: a call it stopped waiting for (the link itself never times out).
enum class CallResult { said, refused, failed, interrupted, timed_out };

class RobotLink {
 public:
  explicit RobotLink(vita::ros::Node& node);
  ~RobotLink();
  RobotLink(const RobotLink&) = delete;
  RobotLink& operator=(const RobotLink&) = delete;

  void show_emotion(const std::string& qt_name);
  void play_gesture(const std::string& qt_name);
  // Whether the robot's side subscribes to both topics (what is published before is lost).
  bool topics_connected() const;
  bool service_exists(const std::string& service) const;

  // Says `text` through `service` (kTalkText or kSay) and returns when the robot has answered:
  // said (status true), refused (status false), failed (no service, the connection broke) or
  // interrupted (by interrupt(), from another thread). Blocks; roscpp's call has no timeout.
  CallResult speak(const std::string& service, const std::string& text);
  // Plays the audio file `filename` in the folder `filepath` on the robot's PC
  // (/qt_robot/audio/play); returns as speak() does, when the robot has played it.
  CallResult play_audio(const std::string& filename, const std::string& filepath);
  // Ends a speak() or play_audio() in progress on another thread by dropping its connection.
  void interrupt();

  bool configure_speech(const std::string& language, int pitch, int speed);
  // The robot's gesture names, or nothing when it has no gesture_list service.
  std::optional<std::vector<std::string>> gesture_list();
  void shutdown();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace qtrobot
