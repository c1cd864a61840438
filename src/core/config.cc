#include "ethead/core/config.h"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>

#include "ethead/core/config_args.h"

namespace ethead {
namespace {

// The deepest nesting of arrays and objects accepted in JSON text (config
// files, --set values, safetensors headers). Real configs nest 3 or 4 levels;
// the bound keeps hostile input (100000 '[') away from nlohmann's recursive
// serializer and copy, which would overflow the stack.
constexpr size_t kMaxJsonDepth = 64;
// Values and user text quoted in error messages are cut to about this many
// characters: a message never holds a whole file or a whole --set value.
constexpr size_t kMaxQuoted = 200;

// `s` itself when short, else its start and how much was left out.
std::string Abbrev(const std::string& s) {
  if (s.size() <= kMaxQuoted) return s;
  return s.substr(0, kMaxQuoted) + "... (" + std::to_string(s.size() - kMaxQuoted) +
         " more characters)";
}

// Appends the compact JSON of `j` to `out`, stopping soon after `out` reaches
// kMaxQuoted characters, and below kMaxJsonDepth levels, so that neither a
// huge nor a deep value is serialized whole.
void DumpBounded(const Json& j, size_t depth, std::string& out) {
  if (out.size() > kMaxQuoted) return;
  if (depth >= kMaxJsonDepth) {
    out += "...";
    return;
  }
  if (j.is_array() || j.is_object()) {
    out += j.is_array() ? '[' : '{';
    bool first = true;
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (out.size() > kMaxQuoted) return;
      if (!first) out += ',';
      first = false;
      if (j.is_object()) out += Abbrev(Json(it.key()).dump()) + ":";
      DumpBounded(*it, depth + 1, out);
    }
    out += j.is_array() ? ']' : '}';
  } else {
    out += Abbrev(j.dump());
  }
}

// A JSON value for an error message: compact, cut after about kMaxQuoted
// characters.
std::string QuoteJson(const Json& j) {
  std::string out;
  DumpBounded(j, 0, out);
  if (out.size() > kMaxQuoted) {
    out.resize(kMaxQuoted);
    out += "...";
  }
  return out;
}

// Throws when JSON text nests arrays and objects deeper than kMaxJsonDepth:
// counts brackets outside strings and comments, before nlohmann sees it.
void CheckNesting(const std::string& text, const std::string& origin) {
  size_t depth = 0;
  for (size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '"') {
      for (++i; i < text.size() && text[i] != '"'; ++i)
        if (text[i] == '\\') ++i;
    } else if (c == '/' && i + 1 < text.size() && text[i + 1] == '/') {
      i = text.find('\n', i);
      if (i == std::string::npos) break;
    } else if (c == '/' && i + 1 < text.size() && text[i + 1] == '*') {
      i = text.find("*/", i + 2);
      if (i == std::string::npos) break;
      ++i;
    } else if (c == '[' || c == '{') {
      ETHEAD_CHECK(++depth <= kMaxJsonDepth, origin, ": JSON nests arrays and objects deeper than ",
                   kMaxJsonDepth, " levels (the limit), at byte ", i);
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
}

// Throws naming the key when an integer exceeds the signed 64-bit range:
// every integer key is int64_t, and nlohmann would hand 2^63 over as a
// negative number.
void CheckIntegerRange(const Json& j, const std::string& key, const std::string& origin) {
  if (j.is_number_unsigned()) {
    ETHEAD_CHECK(j.get<uint64_t>() <= static_cast<uint64_t>(INT64_MAX), origin, ": key '",
                 Abbrev(key), "' is ", j.get<uint64_t>(),
                 ", outside the integer range [-9223372036854775808, 9223372036854775807]");
  } else if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      CheckIntegerRange(*it, key.empty() ? it.key() : key + "." + it.key(), origin);
  } else if (j.is_array()) {
    for (size_t i = 0; i < j.size(); ++i)
      CheckIntegerRange(j[i], key + "[" + std::to_string(i) + "]", origin);
  }
}

}  // namespace

Json ParseJson(const std::string& text, const std::string& origin) {
  CheckNesting(text, origin);
  try {
    Json j = Json::parse(text, nullptr, /*allow_exceptions=*/true,
                         /*ignore_comments=*/true);
    CheckIntegerRange(j, "", origin);
    return j;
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
                Abbrev(pos == std::string::npos ? what : what.substr(pos)));
  } catch (const Json::exception& e) {
    // Valid syntax nlohmann still refuses: a number past double's range
    // ("number overflow parsing '1e3082'", out_of_range.406).
    ETHEAD_FAIL(origin, ": unreadable JSON: ", Abbrev(e.what()));
  }
}

Json LoadJsonFile(const std::string& path) {
  struct stat st;
  ETHEAD_CHECK(::stat(path.c_str(), &st) == 0, "cannot open JSON file '", path,
               "': ", std::strerror(errno));
  ETHEAD_CHECK(S_ISREG(st.st_mode), "JSON file '", path, "' is not a regular file");
  std::ifstream in(path, std::ios::binary);
  ETHEAD_CHECK(in, "cannot open JSON file '", path, "': ", std::strerror(errno));
  std::ostringstream ss;
  ss << in.rdbuf();
  return ParseJson(ss.str(), "JSON file '" + path + "'");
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
               "' must be an object, got ", JsonTypeName(user), " ", QuoteJson(user));
  for (auto it = user.begin(); it != user.end(); ++it) {
    const std::string key = path.empty() ? it.key() : path + "." + it.key();
    auto b = base.find(it.key());
    ETHEAD_CHECK(b != base.end(), origin, ": unknown config key '", Abbrev(key), "'");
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

namespace {

// The node at the key path "a.b.c" of `j`, or null when a part is missing;
// `walked` receives the path up to and including the first missing part.
const Json* FindKey(const Json& j, const std::string& key, std::string* walked) {
  const Json* node = &j;
  size_t start = 0;
  while (true) {
    const size_t dot = key.find('.', start);
    const std::string part = key.substr(start, dot == std::string::npos ? dot : dot - start);
    *walked += (walked->empty() ? "" : ".") + part;
    if (!node->is_object() || !node->contains(part)) return nullptr;
    node = &(*node)[part];
    if (dot == std::string::npos) return node;
    start = dot + 1;
  }
}

}  // namespace

std::optional<std::string> DefaultText(const Json& defaults, const std::string& key) {
  std::string walked;
  const Json* j = FindKey(defaults, key, &walked);
  if (!j) return std::nullopt;
  if (!j->is_string()) return j->dump();
  const std::string s = j->get<std::string>();
  return s.empty() ? std::string("\"\"") : s;
}

void ApplyOverride(Json& config, const std::string& assignment) {
  auto eq = assignment.find('=');
  const std::string origin = "--set '" + Abbrev(assignment) + "'";
  ETHEAD_CHECK(eq != std::string::npos && eq > 0, origin, ": expected key.sub=value");
  const std::string key = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  CheckNesting(text, origin);
  Json value;
  try {
    value = Json::parse(text);
  } catch (const Json::parse_error&) {
    value = text;  // bare words are strings: --set mel.window=hamming
    // JSON strings are UTF-8; other bytes would make every later dump() of
    // the config (messages, config.json of a run) throw nlohmann's type_error.
    try {
      (void)value.dump();
    } catch (const Json::type_error&) {
      ETHEAD_FAIL(origin, ": the value is not valid UTF-8 text");
    }
  } catch (const Json::exception& e) {
    // Valid syntax nlohmann still refuses: a number past double's range
    // ("number overflow parsing '31e308'", out_of_range.406).
    ETHEAD_FAIL(origin, ": unreadable JSON value: ", Abbrev(e.what()));
  }
  CheckIntegerRange(value, key, origin);
  std::string walked;
  const Json* node = FindKey(config, key, &walked);
  ETHEAD_CHECK(node, origin, ": unknown config key '", Abbrev(walked), "'");
  *const_cast<Json*>(node) = value;  // a node of `config`, which is not const
}

namespace detail {

void JsonReader::CheckNoUnknownKeys() const {
  for (auto it = j_.begin(); it != j_.end(); ++it) {
    if (!known_.count(it.key())) {
      std::string known;
      for (const auto& k : known_) known += (known.empty() ? "" : ", ") + k;
      ETHEAD_FAIL("unknown config key '", Abbrev(Join(it.key().c_str())), "' (known: ", known, ")");
    }
  }
}

void ThrowTypeError(const std::string& path, const char* expected, const Json& got) {
  ETHEAD_FAIL("config key '", Abbrev(path), "' expects ", expected, ", got ", JsonTypeName(got),
              " ", QuoteJson(got));
}

}  // namespace detail
}  // namespace ethead
