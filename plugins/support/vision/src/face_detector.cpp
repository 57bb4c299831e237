#include "vita_vision/face_detector.hpp"

#include "vita_vision/face_box.hpp"

#include "vita_face_net/ssd_mobilenet.hpp"
#include "vita_face_net/tiny_face_detector.hpp"

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_transforms/interpolation.h>
#include <dlib/opencv/cv_image.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita::vision {

namespace fs = std::filesystem;

double squash_score(double score) { return 1.0 / (1.0 + std::exp(-score / 0.5)); }

struct HogFaceDetector::Impl {
  dlib::frontal_face_detector detector = dlib::get_frontal_face_detector();
  cv::Mat scaled;
};

HogFaceDetector::HogFaceDetector(DetectorOptions options) : options_(options), impl_(std::make_unique<Impl>()) {
  if (options_.upsample < 0 || options_.upsample > 2)
    throw std::invalid_argument("upsample must be 0, 1 or 2, got " + std::to_string(options_.upsample));
}
HogFaceDetector::~HogFaceDetector() = default;
HogFaceDetector::HogFaceDetector(HogFaceDetector&&) noexcept = default;
HogFaceDetector& HogFaceDetector::operator=(HogFaceDetector&&) noexcept = default;

std::vector<Detection> HogFaceDetector::detect(const cv::Mat& gray) {
  return detect_in(gray, cv::Rect(0, 0, gray.cols, gray.rows));
}

std::vector<Detection> HogFaceDetector::detect_in(const cv::Mat& gray, cv::Rect region) {
  if (gray.type() != CV_8UC1) throw std::invalid_argument("HogFaceDetector: the image must be 8-bit gray");
  region &= cv::Rect(0, 0, gray.cols, gray.rows);
  if (region.width < 8 || region.height < 8) return {};
  const cv::Mat roi = gray(region);
  // Scale: frame pixels per scanned pixel, from the width limit and the upsampling.
  double scale = 1.0;
  if (options_.max_width > 0 && gray.cols > options_.max_width)
    scale = static_cast<double>(gray.cols) / options_.max_width;
  scale /= std::pow(2.0, options_.upsample);
  const cv::Mat* scan = &roi;
  if (scale != 1.0) {
    cv::resize(roi, impl_->scaled, cv::Size(), 1.0 / scale, 1.0 / scale,
               scale > 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
    scan = &impl_->scaled;
  }
  // cv_image wants a mutable Mat; the detector only reads it.
  dlib::cv_image<unsigned char> image(*const_cast<cv::Mat*>(scan));
  std::vector<dlib::rect_detection> found;
  impl_->detector(image, found, options_.threshold);
  std::vector<Detection> out;
  out.reserve(found.size());
  for (const auto& d : found) {
    Detection det;
    // dlib's rectangles are inclusive: right = left + width - 1.
    det.box = cv::Rect2d(region.x + d.rect.left() * scale, region.y + d.rect.top() * scale,
                         static_cast<double>(d.rect.width()) * scale, static_cast<double>(d.rect.height()) * scale);
    det.score = d.detection_confidence;
    det.confidence = squash_score(det.score);
    out.push_back(det);
  }
  std::sort(out.begin(), out.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
  return out;
}

DetectorBackend parse_detector_backend(const std::string& name) {
  if (name == "hog") return DetectorBackend::hog;
  if (name == "ssd_mobilenet") return DetectorBackend::ssd_mobilenet;
  if (name == "tiny_face") return DetectorBackend::tiny_face;
  throw std::invalid_argument("detector backend must be \"hog\", \"ssd_mobilenet\" or \"tiny_face\", got \"" + name +
                              "\"");
}

const char* detector_backend_name(DetectorBackend backend) {
  switch (backend) {
    case DetectorBackend::hog: return "hog";
    case DetectorBackend::ssd_mobilenet: return "ssd_mobilenet";
    case DetectorBackend::tiny_face: return "tiny_face";
  }
  return "?";
}

struct FaceDetector::Impl {
  std::optional<HogFaceDetector> hog;
  std::optional<vita::face_net::SsdMobilenetV1> ssd;
  std::optional<vita::face_net::TinyFaceDetector> tiny;
};

FaceDetector::FaceDetector(DetectorOptions options) : options_(std::move(options)), impl_(std::make_unique<Impl>()) {
  if (!(options_.min_confidence >= 0 && options_.min_confidence < 1))
    throw std::invalid_argument("min_confidence must be in 0..1 (below 1), got " +
                                std::to_string(options_.min_confidence));
  if (options_.max_results < 1)
    throw std::invalid_argument("max_results must be at least 1, got " + std::to_string(options_.max_results));
  if (options_.backend == DetectorBackend::hog) {
    impl_->hog.emplace(options_);
  } else if (options_.backend == DetectorBackend::tiny_face) {
    auto check_size = [](const char* key, int size) {
      if (size < 32 || size % 32 != 0)
        throw std::invalid_argument(std::string(key) + " must be a multiple of 32 (at least 32), got " +
                                    std::to_string(size));
    };
    check_size("tiny_input_size", options_.tiny_input_size);
    check_size("tiny_region_input_size", options_.tiny_region_input_size);
    if (options_.tiny_close_input_size != 0) check_size("tiny_close_input_size", options_.tiny_close_input_size);
    if (!(options_.tiny_score_threshold > 0 && options_.tiny_score_threshold < 1))
      throw std::invalid_argument("tiny_score_threshold must be between 0 and 1 (exclusive), got " +
                                  std::to_string(options_.tiny_score_threshold));
    impl_->tiny.emplace(vita::face_net::TinyFaceDetector::load(options_.tiny_model_dir));
  } else {
    // face-api's SSD options refuse a threshold of 0 (every one of the 5118 anchors would
    // then go through suppression).
    if (options_.min_confidence <= 0)
      throw std::invalid_argument("min_confidence must be above 0 for the ssd_mobilenet backend, got " +
                                  std::to_string(options_.min_confidence));
    impl_->ssd.emplace(vita::face_net::SsdMobilenetV1::load(options_.ssd_model_dir));
  }
}
FaceDetector::~FaceDetector() = default;
FaceDetector::FaceDetector(FaceDetector&&) noexcept = default;
FaceDetector& FaceDetector::operator=(FaceDetector&&) noexcept = default;

namespace {

// The region of the frame as the RGB image face-api's networks read.
vita::face_net::RgbImage region_rgb(const vita::msg::VideoFrame& frame, cv::Rect region) {
  FaceBox cut;
  cut.x = region.x;
  cut.y = region.y;
  cut.width = region.width;
  cut.height = region.height;
  return crop_rgb(frame, cut);
}

// A network's faces, found in `region`, as detections in frame pixels. face-api clips neither
// the SSD's boxes (only to its padded square) nor the tiny detector's: here they are clipped
// to the region, and a box left empty is dropped.
template <typename NetworkFace>
std::vector<Detection> region_faces(cv::Rect region, const std::vector<NetworkFace>& faces) {
  const cv::Rect2d bounds(region);
  std::vector<Detection> out;
  for (const auto& face : faces) {
    Detection d;
    d.box = cv::Rect2d(region.x + face.x, region.y + face.y, face.width, face.height) & bounds;
    d.score = face.score;
    d.confidence = face.score;
    if (d.box.width > 0 && d.box.height > 0) out.push_back(d);
  }
  return out;
}

}  // namespace

std::vector<Detection> FaceDetector::detect(const vita::msg::VideoFrame& frame) {
  return detect_in(frame, cv::Rect(0, 0, frame.width, frame.height));
}

std::vector<Detection> FaceDetector::detect_in(const vita::msg::VideoFrame& frame, cv::Rect region) {
  return scan(frame, region, {options_.tiny_input_size, options_.tiny_close_input_size});
}

std::vector<Detection> FaceDetector::detect_around(const vita::msg::VideoFrame& frame, cv::Rect region) {
  return scan(frame, region, {options_.tiny_region_input_size});
}

std::vector<Detection> FaceDetector::scan(const vita::msg::VideoFrame& frame, cv::Rect region,
                                          std::initializer_list<int> tiny_sizes) {
  region &= cv::Rect(0, 0, frame.width, frame.height);
  std::vector<Detection> out;
  if (impl_->hog) {
    out = impl_->hog->detect_in(frame_gray(frame), region);
    std::erase_if(out, [&](const Detection& d) { return d.confidence < options_.min_confidence; });
  } else if (region.width < 1 || region.height < 1) {
    return {};
  } else if (impl_->tiny) {
    const auto rgb = region_rgb(frame, region);
    std::vector<Detection> all;
    for (const int size : tiny_sizes) {
      if (size == 0) continue;
      vita::face_net::TinyFaceOptions tiny;
      tiny.input_size = size;
      tiny.score_threshold = options_.tiny_score_threshold;
      const auto found = region_faces(region, impl_->tiny->detect(rgb, tiny));
      all.insert(all.end(), found.begin(), found.end());
    }
    // A face seen at both sizes: the better box stays, as within one scan.
    std::stable_sort(all.begin(), all.end(), [](const Detection& a, const Detection& b) { return a.score > b.score; });
    for (const auto& d : all)
      if (std::none_of(out.begin(), out.end(), [&](const Detection& kept) {
            return iou(kept.box, d.box) > vita::face_net::kTinyFaceIouThreshold;
          }))
        out.push_back(d);
  } else {
    vita::face_net::SsdOptions ssd;
    ssd.min_confidence = options_.min_confidence;
    ssd.max_results = options_.max_results;
    out = region_faces(region, impl_->ssd->detect(region_rgb(frame, region), ssd));
  }
  if (out.size() > static_cast<std::size_t>(options_.max_results)) out.resize(options_.max_results);
  return out;
}

fs::path find_face_api_model(const fs::path& explicit_dir, const std::vector<fs::path>& candidates,
                             const std::string& manifest) {
  if (!explicit_dir.empty()) return explicit_dir;  // loading it names what is wrong with it
  std::error_code ec;
  std::string looked;
  for (const auto& dir : candidates) {
    if (fs::is_regular_file(dir / manifest, ec)) return dir;
    looked += (looked.empty() ? "" : ", ") + dir.string();
  }
  throw vita::face_net::ModelError("face-api's " + manifest + " is missing (looked in " + looked +
                                   "; a build copies it there from npm: `npm ci` in plugins/detector/face_expression)");
}

double iou(const cv::Rect2d& a, const cv::Rect2d& b) {
  const cv::Rect2d inter = a & b;
  const double i = inter.area();
  const double u = a.area() + b.area() - i;
  return u > 0 ? i / u : 0.0;
}

double CoacheeTracker::choice_score(const cv::Rect2d& box, cv::Size frame_size) const {
  const double w = frame_size.width, h = frame_size.height;
  if (w <= 0 || h <= 0) return box.area();
  const double cx = box.x + box.width / 2 - w / 2, cy = box.y + box.height / 2 - h / 2;
  const double d = std::hypot(cx, cy) / std::hypot(w / 2, h / 2);
  return box.area() / (w * h) * std::max(0.0, 1.0 - options_.centre_weight * d);
}

std::optional<std::size_t> CoacheeTracker::update(const std::vector<Detection>& detections, cv::Size frame_size) {
  if (last_) {
    std::optional<std::size_t> best;
    double best_iou = options_.min_iou;
    for (std::size_t i = 0; i < detections.size(); ++i) {
      const double o = iou(*last_, detections[i].box);
      if (o >= best_iou) {
        best_iou = o;
        best = i;
      }
    }
    if (best) {
      last_ = detections[*best].box;
      missed_ = 0;
      return best;
    }
    if (++missed_ <= options_.max_missed) return std::nullopt;
    last_.reset();
  }
  if (detections.empty()) return std::nullopt;
  std::size_t chosen = 0;
  double best_score = -1;
  for (std::size_t i = 0; i < detections.size(); ++i) {
    const double s = choice_score(detections[i].box, frame_size);
    if (s > best_score) {
      best_score = s;
      chosen = i;
    }
  }
  last_ = detections[chosen].box;
  missed_ = 0;
  ++track_id_;
  return chosen;
}

void CoacheeTracker::reset() {
  last_.reset();
  missed_ = 0;
}

CoacheeFinder::Result CoacheeFinder::find(const vita::msg::VideoFrame& frame) {
  Result r;
  r.full_scan = !(options_.search_margin > 0 && tracker_.tracking() && since_full_scan_ + 1 < options_.full_scan_every);
  if (r.full_scan) {
    r.faces = detector_.detect(frame);
    since_full_scan_ = 0;
  } else {
    const cv::Rect2d& b = *tracker_.last_box();
    const double m = options_.search_margin;
    const cv::Rect2d grown(b.x - m * b.width, b.y - m * b.height, b.width * (1 + 2 * m), b.height * (1 + 2 * m));
    r.faces = detector_.detect_around(frame, cv::Rect(grown));
    ++since_full_scan_;
  }
  r.coachee = tracker_.update(r.faces, cv::Size(frame.width, frame.height));
  return r;
}

}  // namespace vita::vision
