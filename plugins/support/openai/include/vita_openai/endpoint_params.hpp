// The parameters with which every OpenAI-protocol plugin (language, moderation, speech to text,
// text to speech) reaches its server, declared and read in one place so that they mean the same
// thing, with the same defaults and errors, in every plugin.
#pragma once

#include <vita/contract.hpp>
#include <vita_openai/api.hpp>

#include <memory>
#include <string>

namespace vita::openai {

// base_url (default the OpenAI API; `example` is a local server's root for the docs),
// api_key_env, auth and api_version.
inline void declare_endpoint_params(vita::Contract& c, const std::string& example) {
  c.param("base_url", vita::ParamType::string, "API root, e.g. https://api.openai.com/v1 or " + example)
      .def("https://api.openai.com/v1");
  c.param("api_key_env", vita::ParamType::string,
          "NAME of the environment variable holding the API key (never the key itself); \"\" for no key")
      .def("OPENAI_API_KEY");
  c.param("auth", vita::ParamType::string, "How the key is sent: bearer (Authorization: Bearer), api-key (Azure), none")
      .def("bearer")
      .one_of({"bearer", "api-key", "none"});
  c.param("api_version", vita::ParamType::string, "Azure: appended to every URL as ?api-version=...").def("");
}

// The endpoint those parameters describe, reading the key from the environment; a missing or
// malformed setting is a vita::ConfigError naming the parameter.
inline std::unique_ptr<Endpoint> endpoint_from(const vita::Params& p) {
  try {
    return std::make_unique<Endpoint>(EndpointSettings{p.get<std::string>("base_url"), p.get<std::string>("auth"),
                                                       p.get<std::string>("api_key_env"),
                                                       p.get<std::string>("api_version")});
  } catch (const SettingError& e) {
    throw vita::ConfigError(e.key(), e.what());
  }
}

}  // namespace vita::openai
