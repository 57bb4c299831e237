// Pieces the seqnn tests share: random sequences and architectures by name.
#pragma once

#include <vita_seqnn/network.hpp>

#include <string>
#include <vector>

namespace seqnn_test {

inline vita::seqnn::Architecture arch(const std::string& model, int inputs, int hidden, int layers,
                                      double dropout = 0.0) {
  vita::seqnn::Architecture a;
  vita::seqnn::set_model_name(a, model);
  a.inputs = inputs;
  a.hidden = hidden;
  a.layers = layers;
  a.dropout = dropout;
  return a;
}

// Values in [-scale, scale) from `rng`, rows x cols.
inline Eigen::MatrixXd random_matrix(vita::seqnn::Rng& rng, int rows, int cols, double scale = 1.0) {
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-scale, scale);
  return m;
}

inline std::vector<const vita::seqnn::Sequence*> pointers(const std::vector<vita::seqnn::Sequence>& v) {
  std::vector<const vita::seqnn::Sequence*> p;
  for (const auto& s : v) p.push_back(&s);
  return p;
}

}  // namespace seqnn_test
