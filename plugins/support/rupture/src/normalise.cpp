// z-normalisation with the training windows' statistics (docs/rupture.md).
#include "vita_rupture/normalise.hpp"

#include <stdexcept>
#include <string>

namespace vita::rupture {

namespace {

// Mean and population sd over the rows of the matrices `pick` selects.
template <typename Pick>
void moments(const std::vector<Window>& windows, const std::vector<std::size_t>& train, Eigen::Index features,
             Pick pick, Eigen::RowVectorXd& mean, Eigen::RowVectorXd& sd) {
  mean = Eigen::RowVectorXd::Zero(features);
  Eigen::RowVectorXd square = Eigen::RowVectorXd::Zero(features);
  double rows = 0;
  for (auto i : train) {
    const Eigen::MatrixXd* m = pick(windows[i]);
    if (!m) continue;
    mean += m->colwise().sum();
    rows += static_cast<double>(m->rows());
  }
  if (rows > 0) mean /= rows;
  for (auto i : train) {
    const Eigen::MatrixXd* m = pick(windows[i]);
    if (!m) continue;
    square += (m->rowwise() - mean).array().square().matrix().colwise().sum();
  }
  sd = Eigen::RowVectorXd::Ones(features);
  if (rows > 0) sd = (square / rows).cwiseSqrt();
  for (Eigen::Index j = 0; j < features; ++j)
    if (!(sd(j) >= 1e-12)) sd(j) = 1.0;  // a constant feature maps to 0
}

}  // namespace

ZStats fit_zstats(const std::vector<Window>& windows, const std::vector<std::size_t>& train) {
  if (train.empty()) throw std::invalid_argument("z-normalisation: no training windows");
  for (auto i : train)
    if (i >= windows.size())
      throw std::invalid_argument("z-normalisation: training window " + std::to_string(i) + " of " +
                                  std::to_string(windows.size()));
  ZStats stats;
  moments(
      windows, train, static_cast<Eigen::Index>(kAudioFeatures),
      [](const Window& w) { return w.has_audio ? &w.audio : nullptr; }, stats.audio_mean, stats.audio_sd);
  moments(
      windows, train, static_cast<Eigen::Index>(kFaceFeatures),
      [](const Window& w) { return w.has_face ? &w.face : nullptr; }, stats.face_mean, stats.face_sd);
  return stats;
}

void apply_zstats(const ZStats& stats, Window& w) {
  if (w.has_audio) w.audio = (w.audio.rowwise() - stats.audio_mean).array().rowwise() / stats.audio_sd.array();
  else w.audio.setZero();
  if (w.has_face) w.face = (w.face.rowwise() - stats.face_mean).array().rowwise() / stats.face_sd.array();
  else w.face.setZero();
}

void apply_zstats(const ZStats& stats, std::vector<Window>& windows) {
  for (auto& w : windows) apply_zstats(stats, w);
}

}  // namespace vita::rupture
