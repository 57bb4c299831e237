// Real pipelines of the vision plugins: sensor.camera plays a video file made here with
// cv::VideoWriter, detector.face finds and tracks the coachee, detector.face_landmarks measures
// the tracked box and passes it on, detector.face_expression cuts the same box from the same
// frame; utility.recorder keeps every port. Also sensor.camera's configure-time errors.
#include "../runtime/runtime_helpers.hpp"
#include "vision_test_support.hpp"

#include <nlohmann/json.hpp>

#include <chrono>
#include <map>
#include <thread>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {
using vita_test::real_plugins_header;

std::string recorder(const std::string& id, const std::string& input) {
  return "\n[[node]]\nid = \"" + id + "\"\nplugin = \"utility.recorder\"\nparams = { file = \"" + id +
         ".jsonl\" }\ninputs = { in = \"" + input + "\" }\n";
}

std::vector<json> recorded(const vita_test::TempDir& dir, const std::string& id) {
  std::vector<json> out;
  for (const auto& line : vita_test::read_lines(dir.path() / (id + ".jsonl"))) out.push_back(json::parse(line));
  return out;
}

std::string start_error(const fs::path& file) {
  auto rt = vita_test::make_runtime(file);
  try {
    rt->start();
  } catch (const std::exception& e) {
    rt->stop();
    return e.what();
  }
  rt->stop();
  FAIL("the pipeline started");
  return "";
}

// sensor.camera playing `video` (with `camera_params` added) into detector.face (with
// `face_params` and the frames input `frames_input`), and `extra` (recorders) after them.
fs::path camera_face_pipeline(const vita_test::TempDir& dir, const std::string& name, const fs::path& video,
                              const std::string& camera_params, const std::string& face_params,
                              const std::string& frames_input, const std::string& extra = "") {
  return dir.write(name + ".toml", real_plugins_header(name) + R"(
[[node]]
id = "camera"
plugin = "sensor.camera"
params = { file = ")" + video.string() +
                                       "\"" + camera_params + R"( }

[[node]]
id = "face"
plugin = "detector.face"
params = { )" + face_params + R"( }
inputs = { frames = )" + frames_input + R"( }
)" + extra);
}

// Runs the camera pipeline with recorders of its frames, faces and coachee until `frames`
// frames and as many coachee events are recorded, or the deadline (a hung pipeline, or a
// frame without the coachee) has passed; the recorded frames and coachee events.
std::pair<std::vector<json>, std::vector<json>> run_until_coachee_per_frame(
    const vita_test::TempDir& dir, const std::string& name, const fs::path& video, const std::string& camera_params,
    const std::string& face_params, const std::string& frames_input, std::size_t frames,
    std::chrono::steady_clock::duration deadline_after) {
  const auto file = camera_face_pipeline(
      dir, name, video, camera_params, face_params, frames_input,
      recorder("frames", "camera/frames") + recorder("faces", "face/faces") + recorder("coachee", "face/coachee"));
  auto rt = vita_test::make_runtime(file);
  rt->start();
  const auto deadline = std::chrono::steady_clock::now() + deadline_after;
  auto lines = [&](const char* id) {
    const fs::path f = dir.path() / (std::string(id) + ".jsonl");
    return fs::exists(f) ? vita_test::read_lines(f).size() : std::size_t{0};
  };
  while ((lines("frames") < frames || lines("coachee") < frames) && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  rt->stop();
  return {recorded(dir, "frames"), recorded(dir, "coachee")};
}

}  // namespace

TEST_CASE("camera file -> face -> landmarks -> expression: the coachee measured in every frame", "[vision][pipeline]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "coachee.avi";
  constexpr int kFps = 10;
  vision_test::write_video(video, vision_test::test_scenes(), kFps, 640, 480);

  const auto file = dir.write("vision.toml", real_plugins_header("vision_chain") + R"(
[[node]]
id = "camera"
plugin = "sensor.camera"
params = { file = ")" + video.string() + R"(", stop_at_end = true, fps = 10 }

[[node]]
id = "face"
plugin = "detector.face"
inputs = { frames = "camera/frames" }

[[node]]
id = "landmarks"
plugin = "detector.face_landmarks"
inputs = { frames = "camera/frames", faces = "face/coachee" }

[[node]]
id = "expression"
plugin = "detector.face_expression"
params = { smoothing_s = 0.5 }
inputs = { frames = "camera/frames", faces = "landmarks/faces" }
)" + recorder("frames", "camera/frames") + recorder("faces", "face/faces") +
                                                 recorder("coachee", "face/coachee") +
                                                 recorder("points", "landmarks/landmarks") +
                                                 recorder("measured", "landmarks/faces") +
                                                 recorder("expressions", "expression/expressions"));
  auto rt = vita_test::make_runtime(file);
  rt->start();
  rt->wait();

  const auto frames = recorded(dir, "frames");
  REQUIRE(frames.size() == 2 * kFps);  // every frame of the file, none skipped
  for (const auto& f : frames) {
    CHECK(f["body"]["width"] == 640);
    CHECK(f["body"]["height"] == 480);
    CHECK(f["body"]["format"] == "bgr8");
  }

  // The coachee: found in every frame, near the frame centre, the same track throughout
  // (each scene's coachee sits at the centre, so the second overlaps the first).
  const auto coachee = recorded(dir, "coachee");
  REQUIRE(coachee.size() == frames.size());
  std::map<std::uint64_t, int> coachee_per_frame;
  for (const auto& c : coachee) {
    const auto& d = c["body"]["data"];
    CHECK(c["body"]["label"] == "face");
    CHECK(d["coachee"] == true);
    CHECK(d["track_id"] == 1);
    // detector.face's default backend, named for detector.face_landmarks' box calibration.
    CHECK(d["detector"] == "tiny_face");
    const double cx = d["x"].get<double>() + d["width"].get<double>() / 2;
    const double cy = d["y"].get<double>() + d["height"].get<double>() / 2;
    CHECK(std::abs(cx - 320) < 80);
    CHECK(std::abs(cy - 240) < 120);
    CHECK(d["width"].get<double>() > 100);
    ++coachee_per_frame[d["frame_seq"].get<std::uint64_t>()];
  }
  CHECK(coachee_per_frame.size() == frames.size());

  // All faces: sample6's scene shows the face to the coachee's left too, which is not the
  // coachee. Between full scans detector.face scans near the coachee only (search_margin), so
  // the other face is reported on the full scans (every 10th frame and the first).
  const auto faces = recorded(dir, "faces");
  std::map<std::uint64_t, bool> full_scan;
  std::map<std::uint64_t, int> others;
  for (const auto& f : faces) {
    const auto& d = f["body"]["data"];
    const auto seq = d["frame_seq"].get<std::uint64_t>();
    full_scan[seq] = d["full_scan"].get<bool>();
    if (d["coachee"] == false) ++others[seq];
  }
  CHECK(full_scan[1]);
  CHECK_FALSE(full_scan[2]);
  int full_scans_in_second_scene = 0;
  for (const auto& [seq, full] : full_scan) {
    if (seq <= kFps) continue;
    if (full) {
      ++full_scans_in_second_scene;
      CHECK(others[seq] >= 1);
    }
  }
  CHECK(full_scans_in_second_scene >= 1);

  // Landmarks of each coachee box under OpenFace's names, in the frame, with a pose.
  const auto points = recorded(dir, "points");
  REQUIRE(points.size() == coachee.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const auto& v = points[i]["body"]["values"];
    REQUIRE(v.size() == 139);
    const auto& box = coachee[i]["body"]["data"];
    for (int k = 0; k < 68; ++k) {
      const double x = v["x_" + std::to_string(k)], y = v["y_" + std::to_string(k)];
      CHECK(x > box["x"].get<double>() - 40);
      CHECK(x < box["x"].get<double>() + box["width"].get<double>() + 40);
      CHECK(y > box["y"].get<double>() - 40);
      CHECK(y < box["y"].get<double>() + box["height"].get<double>() + 60);
    }
    for (const char* angle : {"pose_Rx", "pose_Ry", "pose_Rz"}) CHECK(std::abs(v[angle].get<double>()) < 1.0);
  }
  const auto measured = recorded(dir, "measured");
  REQUIRE(measured.size() == coachee.size());
  for (std::size_t i = 0; i < measured.size(); ++i) {
    CHECK(measured[i]["body"]["data"]["landmarks"] == 68);
    CHECK(measured[i]["body"]["data"]["frame_seq"] == coachee[i]["body"]["data"]["frame_seq"]);
    CHECK(measured[i]["body"]["data"]["x"] == coachee[i]["body"]["data"]["x"]);
  }

  // Expressions of the same boxes: one per coachee frame; sample3's middle face smiles.
  const auto expressions = recorded(dir, "expressions");
  REQUIRE(expressions.size() == coachee.size());
  double sum_first_scene = 0;
  for (std::size_t i = 0; i < expressions.size(); ++i) {
    const auto& v = expressions[i]["body"]["values"];
    double total = 0;
    for (const char* label : {"neutral", "happy", "sad", "angry", "fearful", "disgusted", "surprised"})
      total += v[label].get<double>();
    CHECK(total == Approx(1.0).margin(1e-6));
    if (i < static_cast<std::size_t>(kFps)) sum_first_scene += v["valence"].get<double>();
  }
  CHECK(sum_first_scene / kFps > 0.3);
}

TEST_CASE("sensor.camera: sizes, formats, a stream read live, and the end of a file", "[vision][camera]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "clip.avi";
  vision_test::write_video(video, {vision_test::test_scenes()[0]}, 10, 320, 240);
  auto run = [&](const std::string& params) {
    const auto file =
        dir.write("camera.toml", real_plugins_header("camera") +
                                     "\n[[node]]\nid = \"camera\"\nplugin = \"sensor.camera\"\nparams = { " + params +
                                     " }\n" + recorder("frames", "camera/frames"));
    fs::remove(dir.path() / "frames.jsonl");
    auto rt = vita_test::make_runtime(file);
    rt->start();
    rt->wait();
    return recorded(dir, "frames");
  };
  SECTION("a file at its own size, resized, and in gray") {
    const auto own = run("file = \"" + video.string() + "\", stop_at_end = true, fps = 100");
    REQUIRE(own.size() == 10);
    CHECK(own[0]["body"]["width"] == 320);
    CHECK(own[0]["body"]["stride"] == 960);
    const auto resized = run("file = \"" + video.string() +
                             "\", stop_at_end = true, fps = 100, width = 160, height = 100, format = \"gray8\"");
    REQUIRE(resized.size() == 10);
    CHECK(resized[0]["body"]["width"] == 160);
    CHECK(resized[0]["body"]["height"] == 100);
    CHECK(resized[0]["body"]["format"] == "gray8");
    CHECK(resized[0]["body"]["stride"] == 160);
  }
  SECTION("`source` says once, before the first frame, what was opened and the file's own rate") {
    // 10 frames/s in the file, played at 100: the file's own rate is what times its frames.
    const auto file =
        dir.write("source.toml", real_plugins_header("source") +
                                     "\n[[node]]\nid = \"camera\"\nplugin = \"sensor.camera\"\nparams = { "
                                     "file = \"" +
                                     video.string() + "\", stop_at_end = true, fps = 100 }\n" +
                                     "\n[[node]]\nid = \"both\"\nplugin = \"utility.recorder\"\n"
                                     "params = { file = \"both.jsonl\" }\n"
                                     "inputs = { in = [\"camera/frames\", \"camera/source\"] }\n");
    auto rt = vita_test::make_runtime(file);
    rt->start();
    rt->wait();
    const auto lines = recorded(dir, "both");
    REQUIRE(lines.size() == 11);
    std::size_t opened = 0;
    for (const auto& l : lines)
      if (l["source"] == "camera/source") ++opened;
    REQUIRE(opened == 1);
    const json& event = lines.front()["source"] == "camera/source" ? lines.front() : lines.back();
    CHECK(event["body"]["label"] == "opened");
    const json& d = event["body"]["data"];
    CHECK(d["own_fps"].get<double>() == Approx(10.0));
    CHECK(d["own_fps_stated"] == true);
    CHECK(d["fps"].get<double>() == Approx(100.0));
    CHECK(d["width"] == 320);
    CHECK(d["height"] == 240);
    CHECK(d["live"] == false);
    CHECK_THAT(d["source"].get<std::string>(), Contains("clip.avi"));
  }
  SECTION("loop plays the file again") {
    const auto file = dir.write(
        "loop.toml", real_plugins_header("loop") +
                         "\n[[node]]\nid = \"camera\"\nplugin = \"sensor.camera\"\nparams = { file = \"" +
                         video.string() + "\", loop = true, fps = 100 }\n" + recorder("frames", "camera/frames"));
    auto rt = vita_test::make_runtime(file);
    rt->start();
    // The recorder flushes every line; wait (up to a minute on a busy machine) for a second pass.
    for (int i = 0; i < 600 && vita_test::read_lines(dir.path() / "frames.jsonl").size() <= 15; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    rt->stop();
    CHECK(recorded(dir, "frames").size() > 15);
  }
  SECTION("a stream (the file read as a URL) through the capture thread, to its end") {
    const auto frames = run("url = \"" + video.string() + "\", stop_at_end = true, fps = 100");
    // The newest frame wins when frames come faster than they are taken, so some may be
    // replaced; at least the first and the frames before the end are published.
    CHECK(frames.size() >= 1);
    CHECK(frames.size() <= 10);
    for (const auto& f : frames) CHECK(f["body"]["width"] == 320);
  }
}

TEST_CASE("sensor.camera refuses a missing device, file or stream at configure time", "[vision][camera]") {
  vita_test::TempDir dir;
  auto pipeline = [&](const std::string& params) {
    return dir.write("bad.toml", real_plugins_header("bad_camera") +
                                     "\n[[node]]\nid = \"camera\"\nplugin = \"sensor.camera\"\nparams = { " + params +
                                     " }\n" + recorder("frames", "camera/frames"));
  };
  CHECK_THAT(start_error(pipeline("device = 57")),
             Contains("camera device 57") && Contains("/dev/video57") && Contains("could not be opened"));
  CHECK_THAT(start_error(pipeline("file = \"/nonexistent/clip.avi\"")),
             Contains("/nonexistent/clip.avi") && Contains("does not exist"));
  const auto text = dir.write("notes.avi", "this is not a video\n");
  CHECK_THAT(start_error(pipeline("file = \"" + text.string() + "\"")), Contains(text.string()));
  CHECK_THAT(start_error(pipeline("")), Contains("exactly one of `device`"));
  CHECK_THAT(start_error(pipeline("device = 0, file = \"x.avi\"")), Contains("exactly one of") && Contains("got 2"));
  CHECK_THAT(start_error(pipeline("url = \"rtsp://127.0.0.1:9/none\"")), Contains("rtsp://127.0.0.1:9/none"));
}

TEST_CASE("detector.face with backend ssd_mobilenet: the coachee in every frame of a camera file",
          "[vision][pipeline][ssd]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "coachee.avi";
  // The SSD takes about half a second of CPU a frame, longer than the camera's frame time:
  // a blocking queue keeps every frame, and the pipeline runs until detector.face has
  // published the coachee of each (stop_at_end would stop it with frames still queued).
  constexpr int kFps = 3;
  vision_test::write_video(video, vision_test::test_scenes(), kFps, 640, 480);
  // A deadline for a hung pipeline only, far beyond the ~10 s this takes on a busy machine.
  const auto [frames, coachee] = run_until_coachee_per_frame(
      dir, "vision_ssd", video, ", stop_at_end = false, fps = 3", "backend = \"ssd_mobilenet\", search_margin = 0.0",
      "{ from = \"camera/frames\", queue = 16, policy = \"block\" }", 2 * kFps, std::chrono::minutes(5));
  REQUIRE(frames.size() == 2 * kFps);
  REQUIRE(coachee.size() == frames.size());
  for (const auto& c : coachee) {
    const auto& d = c["body"]["data"];
    CHECK(d["track_id"] == 1);
    CHECK(d["full_scan"] == true);  // search_margin 0: the whole frame every time
    CHECK(c["body"]["probability"].get<double>() > 0.5);
    CHECK(c["body"]["probability"] == d["score"]);
    const double cx = d["x"].get<double>() + d["width"].get<double>() / 2;
    CHECK(std::abs(cx - 320) < 80);
    CHECK(d["width"].get<double>() > 100);
  }
  // sample6's scene shows the face beside the coachee too, in every frame (whole-frame scans).
  std::map<std::uint64_t, int> per_frame;
  for (const auto& f : recorded(dir, "faces")) ++per_frame[f["body"]["data"]["frame_seq"].get<std::uint64_t>()];
  int two_face_frames = 0;
  for (const auto& [seq, n] : per_frame) two_face_frames += n >= 2 ? 1 : 0;
  CHECK(two_face_frames >= kFps);
}

// (An unknown backend is refused by the validator from the contract's one_of, with file,
// line and the allowed values.)
TEST_CASE("detector.face refuses min_confidence 0 with the SSD and a model_dir without the model",
          "[vision][pipeline][ssd]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "one.avi";
  vision_test::write_video(video, {vision_test::test_scenes()[0]}, 1, 640, 480);
  auto pipeline = [&](const std::string& params) {
    return camera_face_pipeline(dir, "vision_bad", video, "", params, "\"camera/frames\"");
  };
  CHECK_THAT(start_error(pipeline("backend = \"ssd_mobilenet\", min_confidence = 0.0")),
             Contains("min_confidence") && Contains("ssd_mobilenet"));
  CHECK_THAT(start_error(pipeline("backend = \"ssd_mobilenet\", model_dir = \"" + dir.path().string() + "\"")),
             Contains("model_dir") && Contains((dir.path() / "ssd_mobilenetv1_model-weights_manifest.json").string()));
}

TEST_CASE("detector.face with backend tiny_face: the coachee in every frame, tracked between full scans",
          "[vision][pipeline][tiny]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "coachee.avi";
  // The whole frame every 10th frame, the tracked region (at input 160) in between. A
  // blocking queue keeps every frame on a busy machine. input_size 416, not the default 512:
  // these views of the demo photos are a laptop camera's, with the face a third of the frame
  // wide, and at 512 the network misses sample6's centre face at the scene change (too large
  // for its anchors at that scale: README, "input size"), where 416 and 320 find it.
  constexpr int kFps = 10;
  vision_test::write_video(video, vision_test::test_scenes(), kFps, 640, 480);
  // A deadline for a hung pipeline (or a frame without the coachee) only: the 20 frames take
  // under 2 s of CPU.
  const auto [frames, coachee] = run_until_coachee_per_frame(
      dir, "vision_tiny", video, ", stop_at_end = false, fps = 10", "backend = \"tiny_face\", input_size = 416",
      "{ from = \"camera/frames\", queue = 32, policy = \"block\" }", 2 * kFps, std::chrono::minutes(1));
  REQUIRE(frames.size() == 2 * kFps);
  REQUIRE(coachee.size() == frames.size());
  int region_scans = 0;
  for (const auto& c : coachee) {
    const auto& d = c["body"]["data"];
    CHECK(c["body"]["probability"].get<double>() > 0.3);
    CHECK(c["body"]["probability"] == d["score"]);
    const double cx = d["x"].get<double>() + d["width"].get<double>() / 2;
    CHECK(std::abs(cx - 320) < 80);
    CHECK(d["width"].get<double>() > 100);
    region_scans += d["full_scan"].get<bool>() ? 0 : 1;
  }
  // At most one full scan in 10 frames while the track holds (one more where sample6's scene
  // starts, if the track moves to its face through a new choice).
  CHECK(region_scans >= 2 * kFps - 4);
}

TEST_CASE("detector.face refuses a tiny_face input size that is not a multiple of 32 and a model_dir without the model",
          "[vision][pipeline][tiny]") {
  vita_test::TempDir dir;
  const fs::path video = dir.path() / "one.avi";
  vision_test::write_video(video, {vision_test::test_scenes()[0]}, 1, 640, 480);
  auto pipeline = [&](const std::string& params) {
    return camera_face_pipeline(dir, "vision_bad_tiny", video, "", params, "\"camera/frames\"");
  };
  CHECK_THAT(start_error(pipeline("backend = \"tiny_face\", input_size = 500")),
             Contains("input_size") && Contains("500"));
  CHECK_THAT(start_error(pipeline("backend = \"tiny_face\", region_input_size = 100")),
             Contains("region_input_size") && Contains("100"));
  CHECK_THAT(
      start_error(pipeline("backend = \"tiny_face\", model_dir = \"" + dir.path().string() + "\"")),
      Contains("model_dir") && Contains((dir.path() / "tiny_face_detector_model-weights_manifest.json").string()));
}
