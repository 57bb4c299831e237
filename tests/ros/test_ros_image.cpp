// sensor.ros_image against a real ROS master and the fake QTrobot's camera: a real photo
// published as sensor_msgs/Image in rgb8, bgr8 (rows padded) and mono8 reaches detector.face
// as frames, and a face box comes out where a face is; an encoding VITA's frames cannot carry
// is a warning naming it, once.
#include <vita_test/ros_peers.hpp>
#include "../vision/vision_test_support.hpp"

#include <catch2/catch.hpp>

using namespace ros_test;
using vita::test::shell_quote;
using vita::test::TempDir;
using Catch::Contains;

namespace {

constexpr double kScale = 0.5;  // the photo at half size: 6 MB images would only slow the test

// face-api's demo photo 3 (three frontal faces, marked by hand) as a binary PPM.
fs::path write_photo(const TempDir& dir, int sample) {
  cv::Mat photo = vision_test::read_photo(sample), small, rgb;
  cv::resize(photo, small, cv::Size(), kScale, kScale, cv::INTER_AREA);
  const auto file = dir / "photo.ppm";
  REQUIRE(cv::imwrite(file.string(), small));  // OpenCV writes PPM as binary P6, RGB order
  return file;
}

fs::path camera_pipeline(const TempDir& dir, int frames) {
  return dir.write("camera.toml",
                   "[pipeline]\nname = \"ros-camera\"\nlog_level = \"warn\"\n\n"
                   "[[node]]\nid = \"camera\"\nplugin = \"sensor.ros_image\"\nparams = { frames = " +
                       std::to_string(frames) +
                       " }\n\n"
                       "[[node]]\nid = \"face\"\nplugin = \"detector.face\"\n"
                       "inputs = { frames = { from = \"camera/frames\", queue = 8, policy = \"block\" } }\n\n"
                       "[[node]]\nid = \"record\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
                       (dir / "record.jsonl").string() +
                       "\" }\n"
                       "inputs = { in = [\"camera/frames\", \"face/faces\", \"camera/status\"] }\n");
}

// A master on a port of its own and face-api's demo photo 3 as the camera's image.
struct CameraRig {
  TempDir dir;
  int port = free_port();
  Child core = start_roscore(port, dir.path());
  fs::path photo = write_photo(dir, 3);
};

std::string vita_run(const fs::path& pipeline) {
  return "env VITA_PLUGIN_PATH= " + shell_quote(VITA_EXE) + " run " + shell_quote(pipeline.string());
}

}  // namespace

TEST_CASE("ros_image: a photo on /camera/color/image_raw reaches detector.face, in rgb8, padded bgr8 and mono8",
          "[ros][ros_image][vision]") {
  CameraRig rig;
  const TempDir& dir = rig.dir;
  const fs::path& photo = rig.photo;
  const cv::Mat decoded = cv::imread(photo.string(), cv::IMREAD_COLOR);
  for (const auto& [encoding, padding, format, bpp] :
       {std::tuple{"rgb8", 0, "rgb8", 3}, std::tuple{"bgr8", 13, "bgr8", 3}, std::tuple{"mono8", 5, "gray8", 1}}) {
    INFO(encoding);
    auto fake = start_fake(
        VITA_SOURCE_DIR, dir.path(),
        {"--camera", photo.string(), "--encoding", encoding, "--padding", std::to_string(padding), "--camera-hz", "10"},
        std::string("fake-") + encoding);
    fs::remove(dir / "record.jsonl");
    const auto r = vita::test::run_command("timeout -s KILL 300 " + vita_run(camera_pipeline(dir, 3)));
    INFO(r.out);
    REQUIRE(r.status == 0);
    std::vector<json> frames, faces;
    for (const auto& e : json_lines(dir / "record.jsonl")) {
      if (e["source"] == "camera/frames") frames.push_back(e["body"]);
      if (e["source"] == "face/faces") faces.push_back(e["body"]);
    }
    REQUIRE(frames.size() == 3);
    CHECK(frames[0]["width"] == decoded.cols);
    CHECK(frames[0]["height"] == decoded.rows);
    CHECK(frames[0]["format"] == format);
    CHECK(frames[0]["stride"] == decoded.cols * bpp + padding);
    // The camera's seq and stamp come along: the fake counts from 1 and stamps with ROS's clock.
    CHECK(frames[0]["ros"]["seq"].get<int>() >= 1);
    CHECK(frames[0]["ros"]["stamp_ns"].get<std::int64_t>() > 0);
    // Each box lies on one of the faces marked in the photo (scaled as the photo was).
    REQUIRE(!faces.empty());
    for (const auto& f : faces) {
      const auto& d = f["data"];
      const double cx = d["x"].get<double>() + d["width"].get<double>() / 2;
      const double cy = d["y"].get<double>() + d["height"].get<double>() / 2;
      bool on_a_face = false;
      for (const auto& m : vision_test::marked_photos()[2].faces)
        on_a_face = on_a_face || std::hypot(cx - m.cx * kScale, cy - m.cy * kScale) < d["width"].get<double>() / 2;
      INFO(d.dump());
      CHECK(on_a_face);
    }
  }
}

TEST_CASE("ros_image: an encoding VITA's frames cannot carry is a warning naming it, once, and no frame",
          "[ros][ros_image]") {
  CameraRig rig;
  const TempDir& dir = rig.dir;
  const fs::path& photo = rig.photo;
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(),
                         {"--camera", photo.string(), "--encoding", "yuv422", "--camera-hz", "10"});
  // No frame will ever come, so the run is ended as a user ends it, with SIGINT after a while.
  const auto r = vita::test::run_command("timeout -s INT 6 " + vita_run(camera_pipeline(dir, 1)));
  INFO(r.out);
  CHECK_THAT(r.out, Contains("encoding \"yuv422\" is not one of rgb8, bgr8, mono8"));
  std::size_t warnings = 0;
  for (std::size_t at = r.out.find("yuv422\" is not"); at != std::string::npos;
       at = r.out.find("yuv422\" is not", at + 1))
    ++warnings;
  CHECK(warnings == 1);
  std::size_t frames = 0, bad = 0;
  for (const auto& e : json_lines(dir / "record.jsonl")) {
    frames += e["source"] == "camera/frames";
    bad += e["source"] == "camera/status" && e["body"]["label"] == "bad_image";
  }
  CHECK(frames == 0);
  CHECK(bad == 1);
}

TEST_CASE("ros_image: after roscore and the camera restart, frames come again from the new camera",
          "[ros][ros_image]") {
  CameraRig rig;
  const TempDir& dir = rig.dir;
  const fs::path& photo = rig.photo;
  const std::vector<std::string> camera = {"--camera", photo.string(), "--encoding", "rgb8", "--camera-hz", "10"};
  auto fake = start_fake(VITA_SOURCE_DIR, dir.path(), camera);
  const auto pipeline = dir.write("frames.toml",
                                  "[pipeline]\nname = \"ros-frames\"\nlog_level = \"warn\"\n\n"
                                  "[[node]]\nid = \"camera\"\nplugin = \"sensor.ros_image\"\n\n"
                                  "[[node]]\nid = \"record\"\nplugin = \"utility.recorder\"\nparams = { file = \"" +
                                      (dir / "record.jsonl").string() +
                                      "\" }\ninputs = { in = [\"camera/frames\", \"camera/status\"] }\n");
  Child run({"sh", "-c", "exec " + vita_run(pipeline)}, dir / "vita.out");
  const auto camera_seqs = [&] {
    std::vector<int> seqs;
    for (const auto& e : json_lines(dir / "record.jsonl"))
      if (e["source"] == "camera/frames") seqs.push_back(e["body"]["ros"]["seq"]);
    return seqs;
  };
  for (int i = 0; i < 600 && camera_seqs().size() < 3; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  REQUIRE(camera_seqs().size() >= 3);
  // Master and camera both gone, then both back: the new camera counts its images from 1, and
  // only a subscriber registered with the new master is told about it.
  fake.stop(SIGKILL);
  rig.core.stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  rig.core = start_roscore(rig.port, dir.path());
  auto second = start_fake(VITA_SOURCE_DIR, dir.path(), camera, "fake2");
  const auto before = camera_seqs().size();
  const auto restarted = [&] {
    const auto seqs = camera_seqs();
    for (auto i = before; i < seqs.size(); ++i)
      if (seqs[i] < seqs[before - 1]) return true;
    return false;
  };
  for (int i = 0; i < 600 && !restarted(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  run.stop(SIGINT);
  INFO(vita::test::run_command("cat " + shell_quote((dir / "vita.out").string())).out);
  CHECK(restarted());
  std::size_t lost = 0, back = 0;
  for (const auto& e : json_lines(dir / "record.jsonl")) {
    if (e["source"] != "camera/status") continue;
    lost += e["body"]["label"] == "ros_master_lost";
    back += e["body"]["label"] == "ros_master_back";
  }
  CHECK(lost >= 1);
  CHECK(back >= 1);
}
