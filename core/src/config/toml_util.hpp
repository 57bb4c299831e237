// Helpers shared by the pipeline loader: TOML values as JSON and TOML positions as SourceLocs.
#pragma once

#include <vita/core/diagnostics.hpp>

#include <nlohmann/json.hpp>
#include <toml++/toml.h>

#include <string>

namespace vita::core::config {

// Integers stay int64, floats double, tables objects, arrays arrays; dates and times become
// their TOML text since JSON has no such type.
nlohmann::json to_json(const toml::node& node);

// `file` is passed explicitly because nodes built outside a parsed document (--set values)
// carry no path of their own.
SourceLoc loc_of(const toml::source_region& region, const std::string& file);

// The value as it would be shown back to the user in "got ..." texts.
std::string shown(const toml::node& node);

}  // namespace vita::core::config
