// Combining the audio and face modalities: early fusion feeds one network both feature sets
// side by side; late fusion combines two unimodal networks' probabilities.
#pragma once

#include <vita_seqnn/network.hpp>

#include <optional>
#include <string>

namespace vita::seqnn {

struct LateFusion {
  enum class Rule {
    original,  // the original VITA's: p_audio < pivot ? min(p_audio, p_face) : max(p_audio, p_face)
    mean,
    min,
    max,
  };
  Rule rule = Rule::original;
  double pivot = 0.5;  // the original rule's switch on p_audio
};

// "original", "mean", "min", "max"; std::invalid_argument naming the value and the choices.
LateFusion parse_late_fusion(const std::string& name);
std::string late_fusion_name(const LateFusion& fusion);

double fuse_late(double p_audio, double p_face, const LateFusion& fusion);
// A missing modality leaves the other's probability as it is; none when both are missing.
std::optional<double> fuse_late(std::optional<double> p_audio, std::optional<double> p_face, const LateFusion& fusion);

// The early-fusion input: the audio features then the face features at each time step.
// std::invalid_argument when the two have different numbers of time steps.
Sequence early_fusion_input(const Sequence& audio, const Sequence& face);
// The same for a window that may lack a modality (in training and live alike): its features
// are `mean`'s (the early network's normalisation mean over audio then face, so 0 once
// normalised). std::invalid_argument when `mean` is not audio's plus face's width.
Sequence early_fusion_input(const Sequence& audio, bool has_audio, const Sequence& face, bool has_face,
                            const Eigen::RowVectorXd& mean);

}  // namespace vita::seqnn
