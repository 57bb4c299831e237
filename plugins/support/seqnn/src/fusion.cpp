#include <vita_seqnn/fusion.hpp>

#include <algorithm>
#include <stdexcept>

namespace vita::seqnn {

namespace {

struct RuleName {
  LateFusion::Rule rule;
  const char* name;
};
constexpr RuleName kRuleNames[] = {{LateFusion::Rule::original, "original"},
                                   {LateFusion::Rule::mean, "mean"},
                                   {LateFusion::Rule::min, "min"},
                                   {LateFusion::Rule::max, "max"}};

}  // namespace

LateFusion parse_late_fusion(const std::string& name) {
  for (const auto& r : kRuleNames)
    if (name == r.name) return {r.rule, 0.5};
  throw std::invalid_argument("unknown late-fusion rule '" + name + "' (original, mean, min or max)");
}

std::string late_fusion_name(const LateFusion& fusion) {
  for (const auto& r : kRuleNames)
    if (fusion.rule == r.rule) return r.name;
  return "?";
}

double fuse_late(double p_audio, double p_face, const LateFusion& fusion) {
  switch (fusion.rule) {
    case LateFusion::Rule::mean: return 0.5 * (p_audio + p_face);
    case LateFusion::Rule::min: return std::min(p_audio, p_face);
    case LateFusion::Rule::max: return std::max(p_audio, p_face);
    case LateFusion::Rule::original: break;
  }
  // Below the pivot the audio model's "no" needs the face's agreement to rise; from it on, either
  // model's "yes" counts.
  return p_audio < fusion.pivot ? std::min(p_audio, p_face) : std::max(p_audio, p_face);
}

std::optional<double> fuse_late(std::optional<double> p_audio, std::optional<double> p_face, const LateFusion& fusion) {
  if (p_audio && p_face) return fuse_late(*p_audio, *p_face, fusion);
  return p_audio ? p_audio : p_face;
}

Sequence early_fusion_input(const Sequence& audio, const Sequence& face) {
  if (audio.rows() != face.rows())
    throw std::invalid_argument("early fusion of " + std::to_string(audio.rows()) + " audio time steps with " +
                                std::to_string(face.rows()) + " face time steps");
  Sequence both(audio.rows(), audio.cols() + face.cols());
  both << audio, face;
  return both;
}

Sequence early_fusion_input(const Sequence& audio, bool has_audio, const Sequence& face, bool has_face,
                            const Eigen::RowVectorXd& mean) {
  if (mean.size() != audio.cols() + face.cols())
    throw std::invalid_argument("early fusion: a mean of " + std::to_string(mean.size()) + " features for " +
                                std::to_string(audio.cols()) + " audio and " + std::to_string(face.cols()) + " face");
  Sequence both = early_fusion_input(audio, face);
  if (!has_audio) both.leftCols(audio.cols()).rowwise() = mean.head(audio.cols());
  if (!has_face) both.rightCols(face.cols()).rowwise() = mean.tail(face.cols());
  return both;
}

}  // namespace vita::seqnn
