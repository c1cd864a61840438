#include "weights_util.h"

#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "ethead/core/error.h"
#include "ethead/io/file_util.h"

namespace ethead::backbones::detail {

namespace fs = std::filesystem;

namespace {

std::string JoinList(const std::vector<std::string>& v, size_t max_items = 40) {
  std::string out;
  for (size_t i = 0; i < v.size() && i < max_items; ++i) out += (i ? ", " : "") + v[i];
  if (v.size() > max_items) out += StrCat(", ... (", v.size() - max_items, " more)");
  return out;
}

}  // namespace

std::string FindConfig(const std::string& weights, const std::vector<std::string>& names) {
  std::vector<std::string> tried;
  for (const auto& n : names) {
    if (fs::exists(n)) return n;
    tried.push_back("'" + n + "'");
  }
  ETHEAD_FAIL("no configuration found for '", weights, "' (looked for ", JoinList(tried),
              "); pass the config file explicitly");
}

namespace {

std::string Trim(const std::string& s) {
  size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  size_t e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

// Strips a trailing comment that is not inside quotes.
std::string StripComment(const std::string& s) {
  char quote = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    char c = s[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == '#' && (i == 0 || std::isspace(static_cast<unsigned char>(s[i - 1])))) {
      return s.substr(0, i);
    }
  }
  return s;
}

Json Scalar(const std::string& v) {
  if (v.empty() || v == "null" || v == "~" || v == "Null" || v == "NULL") return nullptr;
  if (v == "true" || v == "True" || v == "TRUE") return true;
  if (v == "false" || v == "False" || v == "FALSE") return false;
  if (v.size() >= 2 && (v.front() == '\'' || v.front() == '"') && v.back() == v.front()) {
    std::string inner = v.substr(1, v.size() - 2);
    if (v.front() == '\'') {  // '' is an escaped quote in single-quoted YAML
      std::string out;
      for (size_t i = 0; i < inner.size(); ++i) {
        out += inner[i];
        if (inner[i] == '\'' && i + 1 < inner.size() && inner[i + 1] == '\'') ++i;
      }
      return out;
    }
    return inner;
  }
  // Numbers: the whole token must parse.
  try {
    size_t pos = 0;
    long long i = std::stoll(v, &pos);
    if (pos == v.size()) return static_cast<int64_t>(i);
  } catch (...) {
  }
  try {
    size_t pos = 0;
    double d = std::stod(v, &pos);
    if (pos == v.size()) return d;
  } catch (...) {
  }
  return v;
}

}  // namespace

Json ParseSimpleYaml(const std::string& text, const std::string& origin) {
  Json root = Json::object();
  // Stack of (indent, object pointer).
  std::vector<std::pair<int, Json*>> stack = {{-1, &root}};
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  std::string pending_key;  // a "key:" with no value opens a mapping at deeper indent
  int pending_indent = -1;
  while (std::getline(in, raw)) {
    ++line_no;
    std::string line = StripComment(raw);
    if (Trim(line).empty()) continue;
    int indent = 0;
    while (indent < static_cast<int>(line.size()) && line[indent] == ' ') ++indent;
    ETHEAD_CHECK(line[indent] != '\t', origin, ":", line_no,
                 ": tabs are not valid YAML indentation");
    std::string body = Trim(line);
    if (body.rfind("- ", 0) == 0 || body == "-") {
      // Block lists are not needed by the configs we read: keep them out.
      continue;
    }
    if (!pending_key.empty()) {
      if (indent > pending_indent) {
        Json& parent = *stack.back().second;
        parent[pending_key] = Json::object();
        stack.emplace_back(pending_indent, &parent[pending_key]);
      } else {
        (*stack.back().second)[pending_key] = nullptr;
      }
      pending_key.clear();
    }
    while (stack.size() > 1 && indent <= stack.back().first) stack.pop_back();
    size_t colon = std::string::npos;
    char quote = 0;
    for (size_t i = 0; i < body.size(); ++i) {
      char c = body[i];
      if (quote) {
        if (c == quote) quote = 0;
      } else if (c == '\'' || c == '"') {
        quote = c;
      } else if (c == ':' && (i + 1 == body.size() || body[i + 1] == ' ')) {
        colon = i;
        break;
      }
    }
    ETHEAD_CHECK(colon != std::string::npos, origin, ":", line_no, ": expected 'key: value', got '",
                 body, "'");
    std::string key = Trim(body.substr(0, colon));
    if (key.size() >= 2 && (key.front() == '\'' || key.front() == '"'))
      key = key.substr(1, key.size() - 2);
    std::string value = Trim(body.substr(colon + 1));
    if (value.empty()) {
      pending_key = key;
      pending_indent = indent;
    } else {
      (*stack.back().second)[key] = Scalar(value);
    }
  }
  if (!pending_key.empty()) (*stack.back().second)[pending_key] = nullptr;
  return root;
}

Json LoadConfigFile(const std::string& path) {
  auto ends = [&](const char* s) {
    std::string e(s);
    return path.size() >= e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0;
  };
  if (ends(".yaml") || ends(".yml")) {
    std::ifstream f(path, std::ios::binary);
    ETHEAD_CHECK(f, "cannot open '", path, "'");
    std::stringstream ss;
    ss << f.rdbuf();
    return ParseSimpleYaml(ss.str(), "'" + path + "'");
  }
  return LoadJsonFile(path);
}

}  // namespace ethead::backbones::detail
