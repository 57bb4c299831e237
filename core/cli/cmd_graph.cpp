// `vita graph`
#include "common.hpp"

#include <vita/core/graph.hpp>

#include <cstdio>
#include <iostream>

namespace vita::cli {
namespace {

using namespace vita::core;

const char* kGraphHelp = R"(vita graph FILE [--svg OUT]

Prints the pipeline as a Graphviz DOT graph (nodes with their ports, data edges labelled
with message types, service calls dashed). With --svg, renders OUT with Graphviz's `dot`.

Exit codes: 0 written, 1 invalid pipeline or `dot` failed or is not installed, 2 usage.
)";

int cmd_graph(const Args& args) {
  std::string file, svg;
  for (std::size_t i = 0; i < args.size(); ++i) {
    if (args[i] == "--svg") {
      if (i + 1 >= args.size()) return usage_error("--svg needs an output file", kGraphHelp);
      svg = args[++i];
    } else if (args[i].rfind("--", 0) == 0) {
      return usage_error("unknown option " + args[i], kGraphHelp);
    } else if (file.empty()) {
      file = args[i];
    } else {
      return usage_error("vita graph takes one pipeline file", kGraphHelp);
    }
  }
  if (file.empty()) return usage_error("vita graph needs a pipeline file", kGraphHelp);
  Checked c = check(file, {});
  if (!c.loaded.ok()) {
    print_errors(c.loaded.errors);
    return kInvalid;
  }
  // Contract errors still allow a drawing (unresolved nodes are marked), so warn only.
  print_errors(c.validated.errors);
  const std::string dot = to_dot(c.loaded.spec, c.validated);
  if (svg.empty()) {
    std::cout << dot;
    return kOk;
  }
  FILE* pipe = popen(("dot -Tsvg -o '" + svg + "'").c_str(), "w");
  if (!pipe) {
    std::cerr << "vita: cannot run Graphviz 'dot'\n";
    return kInvalid;
  }
  std::fwrite(dot.data(), 1, dot.size(), pipe);
  const int status = pclose(pipe);
  if (status != 0) {
    std::cerr << "vita: 'dot' failed (is Graphviz installed? apt-get install graphviz)\n";
    return kInvalid;
  }
  return kOk;
}

const CommandRegistration registration({"graph", "vita graph FILE [--svg OUT]", kGraphHelp, &cmd_graph});

}  // namespace
}  // namespace vita::cli
