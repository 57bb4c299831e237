// TOML values as JSON and TOML positions as SourceLocs: for the pipeline loader, and public
// for the readers of other TOML files in the form of its diagnostics (vita moderate's config).
// Reading a file within the limits every TOML file is held to is vita_toml_read's.
#pragma once

#include <vita/core/diagnostics.hpp>

#include <toml++/toml.h>
#include <nlohmann/json.hpp>
#include <vita_toml_read/read.hpp>

#include <string>

namespace vita::core::config {

// Integers stay int64, floats double, tables objects, arrays arrays; dates and times become
// their TOML text since JSON has no such type. Throws toml_read::TooDeep for a value nested
// deeper than toml_read::kMaxNesting (--set values are checked before; parsed files by
// toml_read).
nlohmann::json to_json(const toml::node& node);

// `file` is passed explicitly because nodes built outside a parsed document (--set values)
// carry no path of their own.
SourceLoc loc_of(const toml::source_region& region, const std::string& file);

// The value as it would be shown back to the user in "got ..." texts.
std::string shown(const toml::node& node);

}  // namespace vita::core::config
