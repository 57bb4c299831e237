#include <vita_toml_read/read.hpp>

#include <fstream>
#include <system_error>
#include <vector>

namespace vita::toml_read {

namespace {

// Reads TOML text just far enough to know how deep each key and value lies: strings and
// comments are skipped whole (a dot or bracket in them is no level), keys are counted by
// their dots, values by their brackets.
class DepthScan {
 public:
  DepthScan(std::string_view text, std::size_t limit) : s_(text), limit_(limit) {}

  std::optional<TextSpot> run() {
    while (i_ < s_.size()) {
      const char c = s_[i_];
      if (c == '\n') {
        newline();
        if (frames_.empty()) at_ = At::line_start;
        continue;
      }
      if (c == ' ' || c == '\t' || c == '\r') {
        ++i_;
        continue;
      }
      if (c == '#') {
        while (i_ < s_.size() && s_[i_] != '\n') ++i_;
        continue;
      }
      switch (at_) {
        case At::line_start:
          if (c == '[') {
            header_ = true;
            header_at_ = spot();
            ++i_;
            aot_ = i_ < s_.size() && s_[i_] == '[';
            if (aot_) ++i_;
            start_key(0);
          } else {
            header_ = false;
            start_key(table_);
          }
          break;
        case At::key:
          if (key_char(c)) return spot();
          break;
        case At::value:
          if (value_char(c)) return spot();
          break;
        case At::after_value: after_value_char(c); break;
      }
      if (found_) return found_;
    }
    return std::nullopt;
  }

 private:
  enum class At { line_start, key, value, after_value };
  struct Frame {
    bool table;  // an inline table; otherwise an array
    std::size_t depth;
  };

  TextSpot spot() const { return TextSpot{line_, static_cast<int>(i_ - line_start_ + 1)}; }

  void newline() {
    ++i_;
    ++line_;
    line_start_ = i_;
  }

  void start_key(std::size_t base) {
    at_ = At::key;
    key_base_ = base;
    parts_ = 1;
  }

  // The tables a key of parts_ parts opens below key_base_ (its last part names the value).
  std::size_t key_tables() const { return key_base_ + parts_ - 1; }

  // True when the key just read goes past the limit.
  bool key_char(char c) {
    if (c == '"' || c == '\'') {
      skip_string();
      return false;
    }
    if (c == '.') {
      ++parts_;
      ++i_;
      return header_ ? parts_ + (aot_ ? 1 : 0) > limit_ : key_tables() > limit_;
    }
    if (header_ && c == ']') {
      table_ = parts_ + (aot_ ? 1 : 0);
      ++i_;
      if (aot_ && i_ < s_.size() && s_[i_] == ']') ++i_;
      at_ = At::after_value;
      if (table_ > limit_) found_ = header_at_;
      return false;
    }
    if (!header_ && c == '=') {
      ++i_;
      at_ = At::value;
      slot_ = key_tables();
      return false;
    }
    if (!header_ && (c == '}' || c == ']')) {  // `{}`, or not TOML
      close();
      return false;
    }
    ++i_;  // a bare key character, or not TOML
    return false;
  }

  bool value_char(char c) {
    if (c == '[' || c == '{') {
      const std::size_t depth = slot_ + 1;
      if (depth > limit_) return true;
      ++i_;
      frames_.push_back(Frame{c == '{', depth});
      if (c == '{') {
        header_ = false;
        start_key(depth);
      } else {
        slot_ = depth;
      }
      return false;
    }
    if (c == ']' || c == '}') {  // `[]`, or a trailing comma
      close();
      return false;
    }
    if (c == '"' || c == '\'') {
      skip_string();
    } else {
      while (i_ < s_.size() && !ends_scalar(s_[i_])) ++i_;
    }
    at_ = At::after_value;
    return false;
  }

  void after_value_char(char c) {
    if (c == ',' && !frames_.empty()) {
      ++i_;
      if (frames_.back().table) {
        header_ = false;
        start_key(frames_.back().depth);
      } else {
        at_ = At::value;
        slot_ = frames_.back().depth;
      }
      return;
    }
    if (c == ']' || c == '}') {
      close();
      return;
    }
    ++i_;  // the rest of a date-time after its space, or not TOML
  }

  void close() {
    ++i_;
    if (!frames_.empty()) frames_.pop_back();
    at_ = At::after_value;
  }

  static bool ends_scalar(char c) {
    return c == ',' || c == ']' || c == '}' || c == '#' || c == ' ' || c == '\t' || c == '\r' || c == '\n';
  }

  // From an opening quote to after the closing one; a string left open ends at the end of its
  // line (single-line) or of the text (multi-line).
  void skip_string() {
    const char q = s_[i_];
    const bool multi = s_.compare(i_, 3, std::string(3, q)) == 0;
    i_ += multi ? 3 : 1;
    while (i_ < s_.size()) {
      const char c = s_[i_];
      if (c == '\n') {
        if (!multi) return;
        newline();
        continue;
      }
      if (c == '\\' && q == '"') {
        ++i_;
        if (i_ < s_.size() && s_[i_] == '\n') {
          if (!multi) return;  // not TOML; the string ends with its line
          newline();           // a line-ending backslash
        } else {
          ++i_;
        }
        continue;
      }
      if (c == q) {
        if (!multi) {
          ++i_;
          return;
        }
        if (s_.compare(i_, 3, std::string(3, q)) == 0) {
          i_ += 3;
          // Up to two more quotes belong to the content: """a"""" is a".
          for (int extra = 0; extra < 2 && i_ < s_.size() && s_[i_] == q; ++extra) ++i_;
          return;
        }
      }
      ++i_;
    }
  }

  std::string_view s_;
  std::size_t limit_;
  std::size_t i_ = 0;
  int line_ = 1;
  std::size_t line_start_ = 0;
  At at_ = At::line_start;
  std::vector<Frame> frames_;
  std::size_t table_ = 0;     // levels of the current [table]
  std::size_t key_base_ = 0;  // levels above the key being read
  std::size_t parts_ = 0;     // parts of that key so far
  std::size_t slot_ = 0;      // levels around the value being read
  bool header_ = false;
  bool aot_ = false;
  TextSpot header_at_;
  std::optional<TextSpot> found_;
};

}  // namespace

std::string where(std::string_view file, int line, int column) {
  std::string out(file);
  if (line > 0) {
    out += ":" + std::to_string(line);
    if (column > 0) out += ":" + std::to_string(column);
  }
  return out;
}

std::string where(std::string_view file, const toml::source_region& region) {
  return where(file, static_cast<int>(region.begin.line), static_cast<int>(region.begin.column));
}

Error::Error(Kind k, std::string f, int l, int c, std::string m)
    : std::runtime_error(where(f, l, c) + ": " + m),
      kind(k),
      file(std::move(f)),
      line(l),
      column(c),
      message(std::move(m)) {}

TooDeep::TooDeep() : std::runtime_error(too_deep_message()) {}

std::optional<TextSpot> find_too_deep(std::string_view text, std::size_t limit) { return DepthScan(text, limit).run(); }

std::string too_deep_message() {
  return "tables and arrays nested more than " + std::to_string(kMaxNesting) +
         " deep (the limit of every TOML file VITA reads; each part of a [header] or dotted key is a level, "
         "and so is each inline table or array)";
}

namespace {
std::string at_most(std::string_view what) {
  return "a " + std::string(what) + " may be at most " + std::to_string(kMaxFileBytes) + " bytes";
}
}  // namespace

std::string too_large_message(std::uintmax_t size, std::string_view what) {
  return "the file is " + std::to_string(size) + " bytes; " + at_most(what);
}

toml::table parse_text(std::string_view text, std::string_view name) {
  const std::string file(name);
  if (text.size() > kMaxFileBytes) throw Error(Error::Kind::too_large, file, 0, 0, too_large_message(text.size()));
  if (auto deep = find_too_deep(text))
    throw Error(Error::Kind::too_deep, file, deep->line, deep->column, too_deep_message());
  try {
    return toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    const auto& at = e.source().begin;
    throw Error(Error::Kind::syntax, file, static_cast<int>(at.line), static_cast<int>(at.column),
                "TOML syntax error: " + std::string(e.description()));
  }
}

toml::table parse_file(const std::filesystem::path& path, std::string_view what) {
  namespace fs = std::filesystem;
  const std::string file = path.string();
  auto unreadable = [&](const std::string& why) {
    return Error(Error::Kind::unreadable, file, 0, 0, "cannot read " + std::string(what) + why);
  };
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw unreadable(": it is a directory");
  if (!fs::exists(path, ec)) throw unreadable(": no such file");
  std::uintmax_t size = fs::file_size(path, ec);
  if (ec) size = kMaxFileBytes;  // a device or a pipe: as much as may be read
  if (size > kMaxFileBytes) throw Error(Error::Kind::too_large, file, 0, 0, too_large_message(size, what));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw unreadable(": it cannot be read");
  // One byte more than expected tells a file that grew, or a device, from one within the limit.
  std::string text(static_cast<std::size_t>(size) + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw unreadable(": it cannot be read");
  text.resize(static_cast<std::size_t>(in.gcount()));
  while (text.size() > size && text.size() <= kMaxFileBytes) {  // it grew: read on, up to the limit
    char more[4096];
    in.read(more, sizeof more);
    if (in.gcount() == 0) break;
    text.append(more, static_cast<std::size_t>(in.gcount()));
  }
  if (text.size() > kMaxFileBytes)
    throw Error(Error::Kind::too_large, file, 0, 0,
                "the file is more than " + std::to_string(kMaxFileBytes) + " bytes; " + at_most(what));
  return parse_text(text, file);
}

}  // namespace vita::toml_read
