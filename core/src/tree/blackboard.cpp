#include "tree_node.hpp"

namespace vita::core::bt {

MapBlackboard::MapBlackboard(nlohmann::json initial) : values_(std::move(initial)) {
  if (!values_.is_object()) values_ = nlohmann::json::object();
}

const nlohmann::json* MapBlackboard::find(std::string_view key) const {
  auto it = values_.find(std::string(key));
  return it == values_.end() ? nullptr : &*it;
}

void MapBlackboard::set(std::string_view key, nlohmann::json value) { values_[std::string(key)] = std::move(value); }

void MapBlackboard::erase(std::string_view key) { values_.erase(std::string(key)); }

const nlohmann::json* walk(const nlohmann::json& value, std::string_view path) {
  const nlohmann::json* v = &value;
  for (std::size_t from = 0; v && !path.empty();) {
    const std::size_t dot = path.find('.', from);
    const std::string part(path.substr(from, dot == std::string_view::npos ? std::string_view::npos : dot - from));
    if (v->is_object()) {
      auto it = v->find(part);
      v = it == v->end() ? nullptr : &*it;
    } else if (v->is_array() && !part.empty() && part.find_first_not_of("0123456789") == std::string::npos) {
      const std::size_t index = std::stoul(part);
      v = index < v->size() ? &(*v)[index] : nullptr;
    } else {
      v = nullptr;
    }
    if (dot == std::string_view::npos) break;
    from = dot + 1;
  }
  return v;
}

const nlohmann::json* resolve(const Blackboard& bb, std::string_view key) {
  if (const nlohmann::json* exact = bb.find(key)) return exact;
  const std::size_t dot = key.find('.');
  if (dot == std::string_view::npos) return nullptr;
  const nlohmann::json* v = bb.find(key.substr(0, dot));
  const std::string_view rest = key.substr(dot + 1);
  return v && !rest.empty() ? walk(*v, rest) : nullptr;  // "answer." names no part of answer
}

std::string value_text(const nlohmann::json& value) {
  if (value.is_string()) return value.get<std::string>();
  if (value.is_null()) return "";
  return value.dump();
}

std::optional<std::string> whole_reference(const std::string& s) {
  if (s.size() < 3 || s.front() != '{' || s.back() != '}') return std::nullopt;
  const std::string key = s.substr(1, s.size() - 2);
  if (key.find_first_of("{}") != std::string::npos) return std::nullopt;
  return key;
}

std::string substitute_text(const std::string& text, const Blackboard& bb) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '{' && i + 1 < text.size() && text[i + 1] == '{') {
      out += '{';
      ++i;
    } else if (c == '}' && i + 1 < text.size() && text[i + 1] == '}') {
      out += '}';
      ++i;
    } else if (c == '{') {
      const std::size_t close = text.find('}', i + 1);
      if (close == std::string::npos) {  // an unmatched brace is kept as written
        out += text.substr(i);
        break;
      }
      const nlohmann::json* v = resolve(bb, std::string_view(text).substr(i + 1, close - i - 1));
      if (v) out += value_text(*v);
      i = close;
    } else {
      out += c;
    }
  }
  return out;
}

nlohmann::json substitute(const nlohmann::json& value, const Blackboard& bb) {
  if (value.is_string()) {
    const std::string& s = value.get_ref<const std::string&>();
    if (auto key = whole_reference(s)) {
      const nlohmann::json* v = resolve(bb, *key);
      return v ? *v : nlohmann::json();
    }
    if (s.find_first_of("{}") == std::string::npos) return value;
    return substitute_text(s, bb);
  }
  if (value.is_object()) {
    nlohmann::json out = nlohmann::json::object();
    for (auto it = value.begin(); it != value.end(); ++it) out[it.key()] = substitute(it.value(), bb);
    return out;
  }
  if (value.is_array()) {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& e : value) out.push_back(substitute(e, bb));
    return out;
  }
  return value;
}

}  // namespace vita::core::bt
