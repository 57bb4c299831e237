// The pipeline as a Graphviz DOT graph: nodes with their ports, data edges labelled with
// message types, service calls dashed, the behaviour tree as one node.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/core/validator.hpp>

#include <string>

namespace vita::core {

std::string to_dot(const PipelineSpec& spec, const ValidationResult& validated);

}  // namespace vita::core
