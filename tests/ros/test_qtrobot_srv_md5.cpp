// The QTrobot's service declarations (plugins/actuator/qtrobot/srv) have the robot's MD5 sums:
// a ROS 1 service call is refused when the caller's sum differs from the server's, so a field
// renamed or retyped here would make every call to a real robot fail.
//
// Three sources agree: the sums gencpp compiled into the plugin's headers, the sums computed
// in Python from the .srv text by the test's own implementation of genmsg's rule
// (srv_md5.py), and the sums LuxAI published in the headers generated from the robot's
// packages (github.com/luxai-qtrobot/software, headers/include/qt_robot_interface/*.h and
// headers/include/qt_gesture_controller/*.h, commit d0d567a).
//
// Compiled as C++17: ROS 1's message headers do not compile as C++20 (robot_link.hpp).
#include <qt_gesture_controller/gesture_list.h>
#include <qt_gesture_controller/gesture_play.h>
#include <qt_robot_interface/audio_play.h>
#include <qt_robot_interface/behavior_talk_text.h>
#include <qt_robot_interface/emotion_show.h>
#include <qt_robot_interface/speech_config.h>
#include <qt_robot_interface/speech_say.h>
#include <vita_test/process.hpp>
#include <vita_test/temp_dir.hpp>

#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

namespace fs = std::filesystem;

namespace {

const fs::path kSrvDir = fs::path(VITA_SOURCE_DIR) / "plugins" / "actuator" / "qtrobot" / "srv";

std::string python_md5(const std::string& package, const std::string& name) {
  const auto r = vita::test::run_command(
      "python3 " + vita::test::shell_quote((fs::path(VITA_SOURCE_DIR) / "tests" / "ros" / "srv_md5.py").string()) +
      " " + vita::test::shell_quote((kSrvDir / package / (name + ".srv")).string()));
  INFO(r.out);
  REQUIRE(r.status == 0);
  return r.out.substr(0, r.out.find('\n'));
}

template <class Srv>
void check(const std::string& package, const std::string& name, const std::string& published) {
  INFO(package + "/" + name);
  CHECK(std::string(ros::service_traits::datatype<Srv>()) == package + "/" + name);
  const std::string compiled = ros::service_traits::md5sum<Srv>();
  CHECK(compiled == python_md5(package, name));
  CHECK(compiled == published);
}

}  // namespace

TEST_CASE("the QTrobot's service types have the robot's MD5 sums", "[ros][qtrobot]") {
  check<qt_robot_interface::speech_say>("qt_robot_interface", "speech_say", "27e2edee8a095bc44ea85df9f9df3f10");
  check<qt_robot_interface::behavior_talk_text>("qt_robot_interface", "behavior_talk_text",
                                                "27e2edee8a095bc44ea85df9f9df3f10");
  check<qt_robot_interface::emotion_show>("qt_robot_interface", "emotion_show", "186befe2a32d448f6a8e15271a5e2624");
  check<qt_robot_interface::speech_config>("qt_robot_interface", "speech_config", "bb0832ad049396f7ac17944e2242235c");
  check<qt_robot_interface::audio_play>("qt_robot_interface", "audio_play", "52268a262dc8cf03d5103995c9714ffa");
  check<qt_gesture_controller::gesture_play>("qt_gesture_controller", "gesture_play",
                                             "b8a4b9991efb6139d3fd7428a2ee4889");
  check<qt_gesture_controller::gesture_list>("qt_gesture_controller", "gesture_list",
                                             "fff31f89d10c3103fdbdb3a5212feb94");
}

TEST_CASE("srv_md5.py tells a changed declaration apart (the comparison above can fail)", "[ros][qtrobot]") {
  vita::test::TempDir dir;
  // One field's type changed (int16 -> int32), as a typo in srv/ would.
  const auto changed =
      dir.write("speech_config.srv", "string language\nint32  pitch\nint16  speed\n---\nbool status\n");
  const auto r = vita::test::run_command(
      "python3 " + vita::test::shell_quote((fs::path(VITA_SOURCE_DIR) / "tests" / "ros" / "srv_md5.py").string()) +
      " " + vita::test::shell_quote(changed.string()));
  REQUIRE(r.status == 0);
  CHECK(r.out.substr(0, 32) != "bb0832ad049396f7ac17944e2242235c");
  // Comments and spacing do not change a sum.
  const auto commented = dir.write(
      "c.srv", "# the voice\nstring   language  # e.g. en-US\nint16 pitch\nint16 speed\n\n---\nbool status\n");
  const auto same = vita::test::run_command(
      "python3 " + vita::test::shell_quote((fs::path(VITA_SOURCE_DIR) / "tests" / "ros" / "srv_md5.py").string()) +
      " " + vita::test::shell_quote(commented.string()));
  CHECK(same.out.substr(0, 32) == "bb0832ad049396f7ac17944e2242235c");
}
