#include <vita/contract.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>

namespace vita {

namespace {
constexpr std::pair<Kind, std::string_view> kKinds[] = {
    {Kind::sensor, "sensor"},         {Kind::detector, "detector"}, {Kind::policy, "policy"},
    {Kind::language, "language"},     {Kind::actuator, "actuator"}, {Kind::utility, "utility"},
    {Kind::moderation, "moderation"},
};

template <typename List>
auto find_named(const List& list, std::string_view name) -> decltype(&list.front()) {
  auto it = std::find_if(list.begin(), list.end(), [&](const auto& e) { return e.name == name; });
  return it == list.end() ? nullptr : &*it;
}

// The shortest text that reads back as `v`: whole values as integers ("65535", not
// "65535.000000" or "6.5535e+04"), fractions as plain decimals ("0.001"), and scientific
// notation only far from 1, where plain digits would be longer.
std::string number_text(double v) {
  char buf[64];
  const bool plain = v == 0 || (std::abs(v) >= 1e-4 && std::abs(v) < 1e15);
  const auto r = plain ? std::to_chars(buf, buf + sizeof buf, v, std::chars_format::fixed)
                       : std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

bool in_range(const ParamSpec& spec, double v) { return !(spec.min && v < *spec.min) && !(spec.max && v > *spec.max); }
}  // namespace

std::string range_text(const ParamSpec& spec) {
  if (spec.min && spec.max) return " in [" + number_text(*spec.min) + ", " + number_text(*spec.max) + "]";
  if (spec.min) return " >= " + number_text(*spec.min);
  if (spec.max) return " <= " + number_text(*spec.max);
  return "";
}

std::string_view to_string(Kind kind) {
  for (const auto& [k, name] : kKinds)
    if (k == kind) return name;
  return "unknown";
}

std::optional<Kind> kind_from_string(std::string_view name) {
  for (const auto& [k, n] : kKinds)
    if (n == name) return k;
  return std::nullopt;
}

std::string_view to_string(ParamType type) {
  switch (type) {
    case ParamType::boolean: return "boolean";
    case ParamType::integer: return "integer";
    case ParamType::number: return "number";
    case ParamType::string: return "string";
    case ParamType::path: return "path";
    case ParamType::string_list: return "list of strings";
    case ParamType::number_list: return "list of numbers";
    case ParamType::table: return "table";
  }
  return "unknown";
}

bool FieldValues::allows(std::string_view value) const {
  return !declared() || std::find(values.begin(), values.end(), value) != values.end();
}

const PortSpec* Contract::find_input(std::string_view port) const { return find_named(inputs, port); }
const PortSpec* Contract::find_output(std::string_view port) const { return find_named(outputs, port); }
const ServiceSpec* Contract::find_offer(std::string_view s) const { return find_named(offers, s); }
const ServiceSpec* Contract::find_call(std::string_view s) const { return find_named(calls, s); }
const ParamSpec* Contract::find_param(std::string_view p) const { return find_named(params, p); }

nlohmann::json to_json(const Contract& c) {
  using nlohmann::json;
  auto ports = [](const std::vector<PortSpec>& list, bool with_required) {
    json out = json::array();
    for (const auto& p : list) {
      json e = {{"name", p.name}, {"type", p.type}, {"doc", p.doc}};
      if (with_required) e["required"] = p.required;
      out.push_back(e);
    }
    return out;
  };
  auto services = [](const std::vector<ServiceSpec>& list) {
    json out = json::array();
    auto values = [](const FieldValues& v) { return json{{"field", v.field}, {"values", v.values}}; };
    for (const auto& s : list) {
      json e = {{"name", s.name},
                {"request", s.request_type},
                {"reply", s.reply_type},
                {"doc", s.doc},
                {"required", s.required}};
      if (s.accepts.declared()) e["accepts"] = values(s.accepts);
      if (s.returns.declared()) e["returns"] = values(s.returns);
      out.push_back(e);
    }
    return out;
  };
  json params = json::array();
  for (const auto& p : c.params) {
    json e = {{"name", p.name}, {"type", std::string(to_string(p.type))}, {"doc", p.doc}, {"required", p.required()}};
    if (!p.required()) e["default"] = p.default_value;
    if (p.min) e["min"] = *p.min;
    if (p.max) e["max"] = *p.max;
    if (!p.choices.empty()) e["choices"] = p.choices;
    params.push_back(e);
  }
  return {{"name", c.name},
          {"kind", std::string(to_string(c.kind))},
          {"summary", c.summary},
          {"version", c.version},
          {"inputs", ports(c.inputs, true)},
          {"outputs", ports(c.outputs, false)},
          {"offers", services(c.offers)},
          {"calls", services(c.calls)},
          {"params", params}};
}

std::string check_param(const ParamSpec& spec, const nlohmann::json& value) {
  const std::string got = value.dump();
  switch (spec.type) {
    case ParamType::boolean:
      if (!value.is_boolean()) return "expected boolean, got " + got;
      return "";
    case ParamType::integer:
      if (!value.is_number_integer()) return "expected integer" + range_text(spec) + ", got " + got;
      if (!in_range(spec, value.get<double>())) return "expected integer" + range_text(spec) + ", got " + got;
      return "";
    case ParamType::number:
      if (!value.is_number()) return "expected number" + range_text(spec) + ", got " + got;
      if (!std::isfinite(value.get<double>()) || !in_range(spec, value.get<double>()))
        return "expected number" + range_text(spec) + ", got " + got;
      return "";
    case ParamType::string:
    case ParamType::path: {
      if (!value.is_string()) return "expected " + std::string(to_string(spec.type)) + ", got " + got;
      if (!spec.choices.empty() &&
          std::find(spec.choices.begin(), spec.choices.end(), value.get<std::string>()) == spec.choices.end()) {
        std::string list;
        for (const auto& c : spec.choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
        return "expected one of " + list + ", got " + got;
      }
      return "";
    }
    case ParamType::string_list:
    case ParamType::number_list: {
      const bool strings = spec.type == ParamType::string_list;
      const std::string what = strings ? "list of strings" : "list of numbers";
      if (!value.is_array()) return "expected " + what + ", got " + got;
      for (const auto& e : value) {
        if (strings ? !e.is_string() : !e.is_number()) return "expected " + what + ", got element " + e.dump();
        if (!strings && !in_range(spec, e.get<double>()))
          return "expected " + what + " each" + range_text(spec) + ", got element " + e.dump();
      }
      return "";
    }
    case ParamType::table:
      if (!value.is_object()) return "expected table, got " + got;
      return "";
  }
  return "unknown parameter type";
}

ResolvedParams resolve_params(const Contract& c, const nlohmann::json& given, const PathResolver& resolve_path) {
  if (!given.is_object() && !given.is_null())
    throw std::invalid_argument("parameters must be a JSON object, got " + given.dump());
  ResolvedParams out;
  auto q = [](const std::string& s) { return "'" + s + "'"; };
  auto path_value = [&](const ParamSpec& spec, const std::string& value, bool is_default) {
    if (value.empty() || !resolve_path) return value;
    return resolve_path(spec, value, is_default);
  };
  for (const auto& [name, value] : given.items()) {
    const ParamSpec* spec = c.find_param(name);
    if (!spec) {
      std::string declared;
      for (const auto& p : c.params) declared += (declared.empty() ? "" : ", ") + p.name;
      out.errors.push_back({name,
                            "unknown parameter " + q(name) + " for plugin " + q(c.name) +
                                "; declared: " + (declared.empty() ? "(none)" : declared),
                            true});
      continue;
    }
    if (std::string problem = check_param(*spec, value); !problem.empty()) {
      out.errors.push_back({name, std::move(problem), true});
      continue;
    }
    try {
      out.values[name] =
          spec->type == ParamType::path ? nlohmann::json(path_value(*spec, value.get<std::string>(), false)) : value;
    } catch (const ConfigError& e) {
      out.errors.push_back({name, e.what(), true});
    }
  }
  for (const auto& spec : c.params) {
    if (given.contains(spec.name)) continue;
    if (spec.required()) {
      const std::string what = std::string(to_string(spec.type)) + range_text(spec);
      out.errors.push_back(
          {spec.name,
           "missing required parameter " + q(spec.name) + " (" + what + (spec.doc.empty() ? "" : ": " + spec.doc) + ")",
           false});
      continue;
    }
    try {
      const bool path_default = spec.type == ParamType::path && spec.default_value.is_string();
      out.values[spec.name] = path_default
                                  ? nlohmann::json(path_value(spec, spec.default_value.get<std::string>(), true))
                                  : spec.default_value;
    } catch (const ConfigError& e) {
      out.errors.push_back({spec.name, e.what(), false});
    }
  }
  return out;
}

const nlohmann::json& Params::at(std::string_view key) const {
  auto it = values_.find(std::string(key));
  if (it == values_.end())
    throw ConfigError(std::string(key), "parameter '" + std::string(key) + "' is not declared in the contract");
  return *it;
}

}  // namespace vita
