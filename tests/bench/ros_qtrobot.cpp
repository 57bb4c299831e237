// Section `ros`: the QTrobot's ROS side against a real roscore on loopback and the rospy fake
// QTrobot (tests/robots/peers/fake_qtrobot.py), with the real plugins called directly:
// - utterance to the robot's service call: from actuator.qtrobot's taking a line to the fake's
//   talkText handler starting (wall clocks of one host), and the whole line (to `spoken`)
//   with a robot that answers at once;
// - frame to face box: from the image's stamp on /camera/color/image_raw (the fake stamps it
//   as it publishes) through sensor.ros_image and detector.face to the face event.
#include <vita_test/ros_peers.hpp>

#include "../plugin/test_helpers.hpp"
#include "node_bench.hpp"

#include <vita/testing.hpp>
#include <vita/vita.hpp>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <map>

namespace vita_bench {

namespace {

using nlohmann::json;

std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

json stats_us(std::vector<double>& us) {
  json j = to_json(summarize(us));
  return j;
}

}  // namespace

json run_ros_qtrobot(const Settings& settings) {
  const int lines = settings.quick ? 10 : 300;
  const int frames = settings.quick ? 5 : 150;
  ScratchDir dir;
  const int port = ros_test::free_port();
  auto core = ros_test::start_roscore(port, dir.path());
  const std::string uri = "http://127.0.0.1:" + std::to_string(port);

  // A 640-pixel-wide camera image of face-api's demo photo 3 (three faces), as bgr8.
  const cv::Mat photo = cv::imread(std::string(VITA_FACE_API_DIR) + "/demo/sample3.jpg", cv::IMREAD_COLOR);
  if (photo.empty()) throw std::runtime_error("ros: cannot read face-api's demo/sample3.jpg");
  cv::Mat camera_image;
  cv::resize(photo, camera_image, cv::Size(640, photo.rows * 640 / photo.cols), 0, 0, cv::INTER_AREA);
  const auto ppm = dir.path() / "camera.ppm";
  cv::imwrite(ppm.string(), camera_image);
  auto fake =
      ros_test::start_fake(VITA_BENCH_SOURCE_DIR, dir.path(),
                           {"--ms-per-char", "0", "--camera", ppm.string(), "--encoding", "bgr8", "--camera-hz", "15"});

  std::printf("\n== ros: QTrobot over ROS 1 (roscore on loopback, the rospy fake robot) ==\n");
  std::printf("  %-58s %6s %10s %10s %10s\n", "", "n", "p50 us", "p99 us", "max us");
  json result;
  result["master"] = uri;

  // Utterance to the robot's service call.
  {
    auto robot = configured_node(
        "actuator.qtrobot",
        {{"master_uri", uri}, {"emotions", {{"happy", "QT/happy"}}}, {"gestures", {{"wave", "QT/hi"}}}});
    vita::testing::RecordingContext ctx;
    robot->start(ctx);
    std::map<std::string, std::int64_t> taken_ns;
    std::vector<double> whole_us;
    for (int i = 0; i < lines; ++i) {
      vita::msg::Utterance u;
      u.text = "Line " + std::to_string(i) + " of the benchmark, as long as a coach's question is.";
      u.emotion = "happy";
      u.gesture = "wave";
      const auto message = u.to_message();
      taken_ns[u.text] = wall_ns();
      const auto t0 = std::chrono::steady_clock::now();
      robot->on_message(ctx, vita::Input{"utterance", message});
      whole_us.push_back(us_since(t0));
    }
    robot->stop(ctx);
    std::vector<double> call_us;
    for (const auto& e : ros_test::json_lines(dir.path() / "fake.jsonl")) {
      if (e.value("call", std::string()) != "talkText" || e["phase"] != "start") continue;
      const auto taken = taken_ns.find(e["message"].get<std::string>());
      if (taken != taken_ns.end())
        call_us.push_back(e["t"].get<double>() * 1e6 - static_cast<double>(taken->second) / 1e3);
    }
    result["utterance_to_talk_text"] = stats_us(call_us);
    result["utterance_to_spoken"] = stats_us(whole_us);
    print_stats_row("utterance -> talkText call at the robot", result["utterance_to_talk_text"]);
    print_stats_row("utterance -> spoken (the robot answers at once)", result["utterance_to_spoken"]);
  }

  // Frame on /camera/color/image_raw to a face box.
  {
    auto camera = configured_node("sensor.ros_image", {{"master_uri", uri}, {"poll_ms", 1}});
    auto face = configured_node("detector.face", json::object());
    vita::testing::RecordingContext camera_ctx, face_ctx;
    std::vector<double> box_us;
    long long boxes = 0;
    camera_ctx.on_publish = [&](const std::string& port, const vita::Message& m) {
      if (port != "frames") return;
      const std::int64_t stamp = m.body.json()["ros"]["stamp_ns"];
      const auto before = face_ctx.published.size();
      face->on_message(face_ctx, vita::Input{"frames", m});
      bool found = false;
      for (auto i = before; i < face_ctx.published.size(); ++i) found = found || face_ctx.published[i].first == "faces";
      boxes += found;
      box_us.push_back(static_cast<double>(wall_ns() - stamp) / 1e3);
    };
    camera->start(camera_ctx);
    face->start(face_ctx);
    const auto timer = camera_ctx.timers.at(0).id;
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60 + frames);
    while (static_cast<int>(box_us.size()) < frames && std::chrono::steady_clock::now() < give_up) {
      camera->on_timer(camera_ctx, timer);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    camera->stop(camera_ctx);
    face->stop(face_ctx);
    result["frame_to_face_box"] = stats_us(box_us);
    result["frames_with_a_box"] = boxes;
    result["image"] = {{"width", camera_image.cols}, {"height", camera_image.rows}, {"encoding", "bgr8"}};
    print_stats_row("frame stamp -> face box (ros_image, detector.face)", result["frame_to_face_box"]);
  }
  return result;
}

}  // namespace vita_bench
