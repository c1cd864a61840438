#include "ethead/core/config.h"

#include <fstream>
#include <sstream>

namespace ethead {

Json ParseJson(const std::string& text, const std::string& origin) {
  try {
    return Json::parse(text, nullptr, /*allow_exceptions=*/true,
                       /*ignore_comments=*/true);
  } catch (const Json::parse_error& e) {
    // nlohmann reports a byte offset; turn it into line and column.
    size_t line = 1, col = 1;
    for (size_t i = 0; i + 1 < e.byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    auto pos = what.find("syntax error");
    ETHEAD_FAIL(origin, ": malformed JSON at line ", line, ", column ", col, ": ",
                pos == std::string::npos ? what : what.substr(pos));
  }
}

Json LoadJsonFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  ETHEAD_CHECK(in, "cannot open config file '", path, "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseJson(ss.str(), "config file '" + path + "'");
}

std::string JsonTypeName(const Json& j) {
  switch (j.type()) {
    case Json::value_t::null:
      return "null";
    case Json::value_t::boolean:
      return "boolean";
    case Json::value_t::number_integer:
    case Json::value_t::number_unsigned:
      return "integer";
    case Json::value_t::number_float:
      return "number";
    case Json::value_t::string:
      return "string";
    case Json::value_t::array:
      return "array";
    case Json::value_t::object:
      return "object";
    default:
      return "value";
  }
}

namespace {
void MergeAt(Json& base, const Json& user, const std::string& path, const std::string& origin) {
  ETHEAD_CHECK(user.is_object(), origin, ": '", path.empty() ? "<root>" : path,
               "' must be an object, got ", JsonTypeName(user), " ", user.dump());
  for (auto it = user.begin(); it != user.end(); ++it) {
    const std::string key = path.empty() ? it.key() : path + "." + it.key();
    auto b = base.find(it.key());
    ETHEAD_CHECK(b != base.end(), origin, ": unknown config key '", key, "'");
    if (b->is_object() && it->is_object()) {
      MergeAt(*b, *it, key, origin);
    } else {
      *b = *it;
    }
  }
}
}  // namespace

void MergeJson(Json& base, const Json& user, const std::string& origin) {
  MergeAt(base, user, "", origin);
}

void ApplyOverride(Json& config, const std::string& assignment) {
  auto eq = assignment.find('=');
  ETHEAD_CHECK(eq != std::string::npos && eq > 0, "--set '", assignment,
               "': expected key.sub=value");
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  Json value;
  try {
    value = Json::parse(text);
  } catch (const Json::parse_error&) {
    value = text;  // bare words are strings: --set mel.window=hamming
  }
  Json* node = &config;
  size_t start = 0;
  std::string walked;
  while (true) {
    size_t dot = key.find('.', start);
    std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
    walked += (walked.empty() ? "" : ".") + part;
    ETHEAD_CHECK(node->is_object() && node->contains(part), "--set '", assignment,
                 "': unknown config key '", walked, "'");
    node = &(*node)[part];
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  *node = value;
}

namespace detail {

void JsonReader::CheckNoUnknownKeys() const {
  for (auto it = j_.begin(); it != j_.end(); ++it) {
    if (!known_.count(it.key())) {
      std::string known;
      for (const auto& k : known_) known += (known.empty() ? "" : ", ") + k;
      ETHEAD_FAIL("unknown config key '", Join(it.key().c_str()), "' (known: ", known, ")");
    }
  }
}

void ThrowTypeError(const std::string& path, const char* expected, const Json& got) {
  ETHEAD_FAIL("config key '", path, "' expects ", expected, ", got ", JsonTypeName(got), " ",
              got.dump());
}

}  // namespace detail
}  // namespace ethead
