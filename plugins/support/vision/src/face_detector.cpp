#include "vita_vision/face_detector.hpp"

#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/opencv/cv_image.h>
#include <dlib/image_transforms/interpolation.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vita_vision {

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
  if (options_.max_width > 0 && gray.cols > options_.max_width) scale = static_cast<double>(gray.cols) / options_.max_width;
  scale /= std::pow(2.0, options_.upsample);
  const cv::Mat* scan = &roi;
  if (scale != 1.0) {
    cv::resize(roi, impl_->scaled, cv::Size(), 1.0 / scale, 1.0 / scale, scale > 1.0 ? cv::INTER_AREA : cv::INTER_LINEAR);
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

CoacheeFinder::Result CoacheeFinder::find(const cv::Mat& gray) {
  Result r;
  r.full_scan = !(options_.search_margin > 0 && tracker_.tracking() && since_full_scan_ + 1 < options_.full_scan_every);
  if (r.full_scan) {
    r.faces = detector_.detect(gray);
    since_full_scan_ = 0;
  } else {
    const cv::Rect2d& b = *tracker_.last_box();
    const double m = options_.search_margin;
    const cv::Rect2d grown(b.x - m * b.width, b.y - m * b.height, b.width * (1 + 2 * m), b.height * (1 + 2 * m));
    r.faces = detector_.detect_in(gray, cv::Rect(grown));
    ++since_full_scan_;
  }
  std::erase_if(r.faces, [&](const Detection& d) { return d.confidence < options_.min_confidence; });
  r.coachee = tracker_.update(r.faces, gray.size());
  return r;
}

}  // namespace vita_vision
