// JSON configuration: every component has a plain config struct with member
// defaults and a `Fields(visitor)` template that names each member once:
//
//   struct MelConfig {
//     int n_fft = 512;
//     std::optional<std::string> norm;          // JSON null when unset
//     template <typename V> void Fields(V& v) { v("n_fft", n_fft); v("norm", norm); }
//     void Validate() const;                    // ranges; throw ethead::Error
//   };
//
// From that one list come the JSON round trip (ToJson / FromJson), the check
// that a user file names only known keys with values of the right type, and
// `--set key.sub=value` overrides. Errors name the full key path, the value and
// the file it came from. Nested structs, std::vector and std::optional work.
#ifndef ETHEAD_CORE_CONFIG_H_
#define ETHEAD_CORE_CONFIG_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "ethead/core/error.h"

namespace ethead {

using Json = nlohmann::json;

// Reads and parses a JSON file; errors name the file, line and column.
Json LoadJsonFile(const std::string& path);
// Parses JSON text; `origin` names the source in error messages.
Json ParseJson(const std::string& text, const std::string& origin);

// Merges `user` into `base`: every key of `user` must exist in `base` (an
// unknown key is an error naming it and `origin`), objects merge recursively,
// other values replace. Type agreement is checked later by FromJson.
void MergeJson(Json& base, const Json& user, const std::string& origin);

// Applies one "a.b.c=value" assignment to `config`; the key path must exist.
// The value is parsed as JSON when it parses (1, 2.5, true, null, [1,2],
// "text"), else taken as a plain string.
void ApplyOverride(Json& config, const std::string& assignment);

// Type name of a JSON value for messages ("integer", "string", ...).
std::string JsonTypeName(const Json& j);

namespace detail {

template <typename T, typename = void>
struct HasValidate : std::false_type {};
template <typename T>
struct HasValidate<T, std::void_t<decltype(std::declval<const T&>().Validate())>> : std::true_type {
};

template <typename T>
struct IsVector : std::false_type {};
template <typename T>
struct IsVector<std::vector<T>> : std::true_type {};
template <typename T>
struct IsOptional : std::false_type {};
template <typename T>
struct IsOptional<std::optional<T>> : std::true_type {};

template <typename T>
const char* TypeName() {
  if constexpr (std::is_same_v<T, bool>)
    return "boolean";
  else if constexpr (std::is_integral_v<T>)
    return "integer";
  else if constexpr (std::is_floating_point_v<T>)
    return "number";
  else if constexpr (std::is_same_v<T, std::string>)
    return "string";
  else if constexpr (IsVector<T>::value)
    return "array";
  else
    return "object";
}

class JsonWriter;
class JsonReader;

template <typename T>
Json ValueToJson(const T& v);
template <typename T>
void ValueFromJson(const Json& j, const std::string& path, T* out);

class JsonWriter {
 public:
  template <typename T>
  void operator()(const char* key, const T& value) {
    out[key] = ValueToJson(value);
  }
  Json out = Json::object();
};

class JsonReader {
 public:
  JsonReader(const Json& j, std::string path) : j_(j), path_(std::move(path)) {}
  template <typename T>
  void operator()(const char* key, T& value) {
    known_.insert(key);
    auto it = j_.find(key);
    if (it == j_.end()) return;  // keep the default
    ValueFromJson(*it, Join(key), &value);
  }
  // Throws on keys of the object that no field consumed.
  void CheckNoUnknownKeys() const;

 private:
  std::string Join(const char* key) const {
    return path_.empty() ? std::string(key) : path_ + "." + key;
  }
  const Json& j_;
  std::string path_;
  std::set<std::string> known_;
};

template <typename T>
Json ValueToJson(const T& v) {
  if constexpr (IsOptional<T>::value) {
    return v ? ValueToJson(*v) : Json(nullptr);
  } else if constexpr (IsVector<T>::value) {
    Json a = Json::array();
    for (const auto& e : v) a.push_back(ValueToJson(e));
    return a;
  } else if constexpr (std::is_arithmetic_v<T> || std::is_same_v<T, std::string>) {
    return Json(v);
  } else {
    JsonWriter w;
    const_cast<T&>(v).Fields(w);
    return w.out;
  }
}

[[noreturn]] void ThrowTypeError(const std::string& path, const char* expected, const Json& got);

template <typename T>
void ValueFromJson(const Json& j, const std::string& path, T* out) {
  if constexpr (IsOptional<T>::value) {
    if (j.is_null()) {
      out->reset();
    } else {
      typename T::value_type v{};
      if (out->has_value()) v = **out;
      ValueFromJson(j, path, &v);
      *out = std::move(v);
    }
  } else if constexpr (std::is_same_v<T, bool>) {
    if (!j.is_boolean()) ThrowTypeError(path, "boolean", j);
    *out = j.get<bool>();
  } else if constexpr (std::is_integral_v<T>) {
    if (!j.is_number_integer()) ThrowTypeError(path, "integer", j);
    *out = j.get<T>();
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!j.is_number()) ThrowTypeError(path, "number", j);
    *out = j.get<T>();
  } else if constexpr (std::is_same_v<T, std::string>) {
    if (!j.is_string()) ThrowTypeError(path, "string", j);
    *out = j.get<std::string>();
  } else if constexpr (IsVector<T>::value) {
    if (!j.is_array()) ThrowTypeError(path, "array", j);
    out->clear();
    for (size_t i = 0; i < j.size(); ++i) {
      typename T::value_type v{};
      ValueFromJson(j[i], path + "[" + std::to_string(i) + "]", &v);
      out->push_back(std::move(v));
    }
  } else {
    if (!j.is_object()) ThrowTypeError(path, "object", j);
    JsonReader r(j, path);
    out->Fields(r);
    r.CheckNoUnknownKeys();
    if constexpr (HasValidate<T>::value) {
      if (path.empty()) {
        out->Validate();
      } else {
        WithContext("'" + path + "'", [&] { out->Validate(); });
      }
    }
  }
}

}  // namespace detail

// Struct -> JSON object (every field, defaults included).
template <typename T>
Json ToJson(const T& config) {
  return detail::ValueToJson(config);
}

// JSON object -> struct. Keys absent from `j` keep the struct's defaults;
// unknown keys and wrong types throw, naming `path`-prefixed keys. Calls
// Validate() of every struct (nested ones too) that has one.
template <typename T>
T FromJson(const Json& j, const std::string& path, T base) {
  detail::ValueFromJson(j, path, &base);  // validates nested structs on the way
  return base;
}
// Without a `base`, the struct's defaults. (Not a default argument `T base =
// T{}`: GCC 12 then reports the temporary's std::string members as
// -Wmaybe-uninitialized at every call, a false positive of its SSO analysis.)
template <typename T>
T FromJson(const Json& j, const std::string& path = "") {
  T base;
  detail::ValueFromJson(j, path, &base);
  return base;
}

// The whole chain a tool applies: the struct's defaults, then the user's file
// (if `file` is non-empty; optionally the sub-object `section` of it), then the
// --set overrides, then validation.
// The same chain on a user file already read: `user` is the content of the
// file `origin` names (for messages; "" = no file, `user` ignored).
template <typename T>
T ResolveConfigJson(const Json& user, const std::string& origin,
                    const std::vector<std::string>& sets, const T& defaults) {
  Json j = ToJson(defaults);
  if (!origin.empty()) MergeJson(j, user, "'" + origin + "'");
  for (const auto& s : sets) ApplyOverride(j, s);
  return WithContext(origin.empty() ? "config" : "config '" + origin + "'",
                     [&] { return FromJson<T>(j, "", defaults); });
}
template <typename T>
T ResolveConfig(const std::string& file, const std::vector<std::string>& sets, const T& defaults) {
  return ResolveConfigJson<T>(file.empty() ? Json() : LoadJsonFile(file), file, sets, defaults);
}
template <typename T>
T ResolveConfig(const std::string& file, const std::vector<std::string>& sets) {
  const T defaults{};
  return ResolveConfig<T>(file, sets, defaults);
}

}  // namespace ethead

#endif  // ETHEAD_CORE_CONFIG_H_
