// A node's static contract: what it is, which typed ports and services it has and which
// parameters it takes. Tools (`vita plugins`, `vita validate`, `vita graph`) read it without
// running the node, and the host checks a pipeline file against it before anything starts.
#pragma once

#include <nlohmann/json.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vita {

// moderation: a safety screen that answers whether a line may be said (moderation.local,
// moderation.openai); it was listed as a detector before ABI 4.
enum class Kind { sensor, detector, policy, language, actuator, utility, moderation };

std::string_view to_string(Kind kind);
std::optional<Kind> kind_from_string(std::string_view name);

enum class ParamType {
  boolean,
  integer,
  number,  // integer or floating point in the file, double in the node
  string,
  path,  // a string resolved against the directory of the file that set it; "" = unset
  string_list,
  number_list,
  table,  // any TOML table, handed over as JSON
};

std::string_view to_string(ParamType type);

struct ParamSpec {
  std::string name;
  ParamType type = ParamType::string;
  nlohmann::json default_value;  // null: the parameter is required
  std::optional<double> min;     // numbers, and list/string lengths
  std::optional<double> max;
  std::vector<std::string> choices;  // allowed values of a string parameter
  std::string doc;

  bool required() const { return default_value.is_null(); }
  // Fluent setters so contracts read as declarations.
  ParamSpec& def(nlohmann::json value) {
    default_value = std::move(value);
    return *this;
  }
  ParamSpec& range(double lo, double hi) {
    min = lo;
    max = hi;
    return *this;
  }
  ParamSpec& at_least(double lo) {
    min = lo;
    return *this;
  }
  ParamSpec& one_of(std::vector<std::string> values) {
    choices = std::move(values);
    return *this;
  }
};

// Message type names used on ports; see messages.hpp. "any" accepts every type.
struct PortSpec {
  std::string name;
  std::string type;
  std::string doc;
  bool required = true;  // inputs only: a required input must be wired
};

// The values one field of a message can take, where a contract can name them. `field` is a
// dotted path into the message body: "fields.action" for a record's field `action`, "action"
// for a DialogueAction's. An empty `field` declares nothing: any value.
struct FieldValues {
  std::string field;
  std::vector<std::string> values;

  bool declared() const { return !field.empty(); }
  bool allows(std::string_view value) const;  // also true when nothing is declared
};

struct ServiceSpec {
  std::string name;
  std::string request_type;
  std::string reply_type;
  std::string doc;
  bool required = true;  // called services only: a required call must be wired
  // Offers only. `accepts`: the service serves only requests whose field has one of these
  // values (others are errors), so `vita validate` refuses a tree that can send another.
  // `returns`: the values the reply's field can carry, so the validator can follow a value
  // the tree stores from this reply into a request to another service.
  FieldValues accepts;
  FieldValues returns;

  ServiceSpec& accepting(std::string field, std::vector<std::string> values) {
    accepts = {std::move(field), std::move(values)};
    return *this;
  }
  ServiceSpec& returning(std::string field, std::vector<std::string> values) {
    returns = {std::move(field), std::move(values)};
    return *this;
  }
};

struct Contract {
  std::string name;  // e.g. "policy.dqn"; the library file is vita-<name>.so
  Kind kind = Kind::utility;
  std::string summary;
  std::string version = "0.1.0";
  std::vector<PortSpec> inputs;
  std::vector<PortSpec> outputs;
  std::vector<ServiceSpec> offers;  // services this node answers
  std::vector<ServiceSpec> calls;   // services this node calls, wired in the pipeline file
  std::vector<ParamSpec> params;

  Contract() = default;
  Contract(std::string name_, Kind kind_, std::string summary_)
      : name(std::move(name_)), kind(kind_), summary(std::move(summary_)) {}

  Contract& input(std::string port, std::string type, std::string doc, bool required = true) {
    inputs.push_back({std::move(port), std::move(type), std::move(doc), required});
    return *this;
  }
  Contract& optional_input(std::string port, std::string type, std::string doc) {
    return input(std::move(port), std::move(type), std::move(doc), false);
  }
  Contract& output(std::string port, std::string type, std::string doc) {
    outputs.push_back({std::move(port), std::move(type), std::move(doc), false});
    return *this;
  }
  // Returns the new service so that accepted and returned values can be chained onto it.
  ServiceSpec& offer(std::string service, std::string request, std::string reply, std::string doc) {
    offers.push_back({std::move(service), std::move(request), std::move(reply), std::move(doc), false, {}, {}});
    return offers.back();
  }
  Contract& call(std::string service, std::string request, std::string reply, std::string doc, bool required = true) {
    calls.push_back({std::move(service), std::move(request), std::move(reply), std::move(doc), required, {}, {}});
    return *this;
  }
  // Returns the new parameter so that defaults and ranges can be chained onto it.
  ParamSpec& param(std::string pname, ParamType type, std::string doc) {
    params.push_back({});
    ParamSpec& p = params.back();
    p.name = std::move(pname);
    p.type = type;
    p.doc = std::move(doc);
    return p;
  }

  const PortSpec* find_input(std::string_view port) const;
  const PortSpec* find_output(std::string_view port) const;
  const ServiceSpec* find_offer(std::string_view service) const;
  const ServiceSpec* find_call(std::string_view service) const;
  const ParamSpec* find_param(std::string_view pname) const;
};

// The whole contract as JSON (used by `vita plugins --json` and tooling).
nlohmann::json to_json(const Contract& contract);

// Thrown by Node::configure (and by the host's parameter check) for a bad parameter.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(std::string key, const std::string& what) : std::runtime_error(what), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

// Checks `value` against `spec`. Returns an empty string when it fits, otherwise what was
// expected ("expected integer in [1, 48000], got \"fast\""). Used by the host's validator
// and usable by plugins for values they read at run time.
std::string check_param(const ParamSpec& spec, const nlohmann::json& value);

// The range of `spec` as check_param and `vita plugins` write it: " in [1, 65535]",
// " >= 0", " <= 0.5", or "" without bounds. Integers print as integers, numbers as the
// shortest decimal that reads back as the same value.
std::string range_text(const ParamSpec& spec);

// One parameter refused by resolve_params: its name, what is wrong, and whether the pipeline
// file gave it (so the host can point at the value; otherwise at the node).
struct ParamError {
  std::string name;
  std::string message;
  bool given = false;
};

// The values a node receives, and what was refused on the way.
struct ResolvedParams {
  nlohmann::json values = nlohmann::json::object();
  std::vector<ParamError> errors;  // given values in key order, then missing ones in contract order
  bool ok() const { return errors.empty(); }
};

// Turns a non-empty `path` value (given, or the contract's default) into the one the node
// receives; throws ConfigError to refuse it. Without one, paths are taken as written.
using PathResolver = std::function<std::string(const ParamSpec& spec, const std::string& value, bool is_default)>;

// The host's parameter check, in one place for the host's validator and vita/testing.hpp:
// every given value must be declared and pass check_param; every declared parameter not
// given takes its default, and a required one missing is an error.
ResolvedParams resolve_params(const Contract& contract, const nlohmann::json& given,
                              const PathResolver& resolve_path = {});

// The parameters a node receives: every declared parameter is present, checked and
// defaulted by the host before configure() runs; `path` values are already absolute.
class Params {
 public:
  Params() = default;
  explicit Params(nlohmann::json values, std::filesystem::path data_dir = {})
      : values_(std::move(values)), data_dir_(std::move(data_dir)) {}

  bool has(std::string_view key) const { return values_.contains(std::string(key)); }
  const nlohmann::json& raw() const { return values_; }
  const nlohmann::json& at(std::string_view key) const;
  // This plugin's installed data folder, <prefix>/share/vita/<plugin name>/ beside the
  // lib/vita/plugins/ it was loaded from (the build tree has the same layout), as OBS gives a
  // module its data path. The host sets it; it is empty where there is none (a Params made by
  // hand), and the folder need not exist for a plugin that installs no data.
  const std::filesystem::path& data_dir() const { return data_dir_; }

  template <typename T>
  T get(std::string_view key) const {
    try {
      return at(key).get<T>();
    } catch (const nlohmann::json::exception& e) {
      throw ConfigError(std::string(key), "parameter '" + std::string(key) + "': " + e.what());
    }
  }

 private:
  nlohmann::json values_ = nlohmann::json::object();
  std::filesystem::path data_dir_;
};

}  // namespace vita
