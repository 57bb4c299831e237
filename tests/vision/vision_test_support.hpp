// Shared by the vision tests: face-api's demo photos (demo/sample1-6.jpg, group photos of 3 to
// 5 people) with every visible face marked by hand, and a video file made from them.
#pragma once

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace vision_test {

inline std::filesystem::path demo_photo(int n) {
  return std::filesystem::path(VITA_FACE_API_DIR) / "demo" / ("sample" + std::to_string(n) + ".jpg");
}

inline cv::Mat read_photo(int n) {
  const cv::Mat image = cv::imread(demo_photo(n).string(), cv::IMREAD_COLOR);
  if (image.empty())
    throw std::runtime_error(demo_photo(n).string() + ": cannot read (run npm ci in plugins/detector/face_expression)");
  return image;
}

// One visible face, marked by looking at the photo: the centre of the face in pixels of the
// full-size photo, and whether it is turned or tilted so far from the camera that a frontal
// detector is not expected to find it.
struct MarkedFace {
  double cx, cy;
  bool frontal;
  const char* what;
};

struct MarkedPhoto {
  int sample;
  std::vector<MarkedFace> faces;  // every visible face; faces.size() is the expected count
};

// Counted by eye from each photo (viewed whole): 3, 3, 3, 4, 5 and 4 people, each face visible.
inline const std::vector<MarkedPhoto>& marked_photos() {
  static const std::vector<MarkedPhoto> photos = {
      {1,
       {{484, 484, true, "left, clown make-up"},
        {1559, 341, true, "right, head tilted, laughing"},
        {938, 580, true, "middle, looking down"}}},
      {2,
       {{1538, 304, true, "right, eyes down"},
        {983, 369, false, "middle, head bowed, looking down"},
        {418, 238, false, "left, turned to profile"}}},
      {3, {{675, 484, true, "left"}, {1607, 460, true, "right, smiling"}, {1154, 380, true, "middle, smiling"}}},
      {4,
       {{1319, 284, true, "right, laughing"},
        {723, 221, true, "second from left"},
        {1058, 317, true, "second from right, looking down"},
        {363, 344, false, "left, turned away over her shoulder"}}},
      {5,
       {{881, 224, true, "top"},
        {723, 556, true, "left middle"},
        {484, 1034, true, "bottom left"},
        {1180, 324, true, "top right"},
        {1488, 556, true, "right"}}},
      {6,
       {{1273, 484, true, "third from left"},
        {747, 484, true, "second from left"},
        {380, 638, true, "left"},
        {1559, 436, true, "right"}}},
  };
  return photos;
}

// A box is on a marked face when its centre is within this distance of the face's centre
// (the faces in these photos are 180 to 260 px wide).
inline constexpr double kOnFacePixels = 100.0;

// One second of a test video: a region of a demo photo centred on (cx, cy), 960x720 photo
// pixels, so that its faces are about 145 px wide in a 640x480 frame.
struct VideoScene {
  int sample;
  int cx, cy;
};

// Writes an MJPG .avi with one second (`fps` identical frames) per scene, width x height.
inline void write_video(const std::filesystem::path& file, const std::vector<VideoScene>& scenes, int fps, int width,
                        int height) {
  cv::VideoWriter writer(file.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps, cv::Size(width, height));
  if (!writer.isOpened()) throw std::runtime_error(file.string() + ": cv::VideoWriter cannot write MJPG");
  for (const auto& scene : scenes) {
    const cv::Mat photo = read_photo(scene.sample);
    const cv::Rect region = cv::Rect(scene.cx - 480, scene.cy - 360, 960, 720) & cv::Rect(0, 0, photo.cols, photo.rows);
    cv::Mat frame;
    cv::resize(photo(region), frame, cv::Size(width, height), 0, 0, cv::INTER_AREA);
    for (int i = 0; i < fps; ++i) writer.write(frame);
  }
}

// The scenes the pipeline and CLI tests play: sample3's middle face (a smile, the faces on
// either side half cut off at the edges) and sample6's third face from the left (with the
// right-hand face beside it).
inline const std::vector<VideoScene>& test_scenes() {
  static const std::vector<VideoScene> scenes = {{3, 1154, 380}, {6, 1273, 484}};
  return scenes;
}

}  // namespace vision_test
