// The one exception type of ethead. Library code throws ethead::Error (never
// exits); tools catch it at the top and print what() with a non-zero exit.
// An Error carries a message and a chain of context lines added as it travels
// up ("while reading 'x.npz'", "member 'exp'"), so the final message names the
// file and the problem.
#ifndef ETHEAD_CORE_ERROR_H_
#define ETHEAD_CORE_ERROR_H_

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ethead {

class Error : public std::exception {
 public:
  explicit Error(std::string message);

  // Adds a line of context ("reading 'a.wav'"); outermost context comes first
  // in what().
  Error& AddContext(std::string context);

  const char* what() const noexcept override { return full_.c_str(); }
  const std::string& message() const { return message_; }
  const std::vector<std::string>& context() const { return context_; }

 private:
  void Rebuild();
  std::string message_;
  std::vector<std::string> context_;  // innermost first
  std::string full_;
};

namespace detail {
inline void StreamAll(std::ostringstream&) {}
template <typename T, typename... Rest>
void StreamAll(std::ostringstream& os, const T& v, const Rest&... rest) {
  os << v;
  StreamAll(os, rest...);
}
}  // namespace detail

// Concatenates the arguments with operator<< into one string.
template <typename... Args>
std::string StrCat(const Args&... args) {
  std::ostringstream os;
  detail::StreamAll(os, args...);
  return os.str();
}

// Runs fn(); an ethead::Error escaping it gets `context` added and is rethrown.
template <typename Fn>
auto WithContext(const std::string& context, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (Error& e) {
    e.AddContext(context);
    throw;
  }
}

}  // namespace ethead

// ETHEAD_CHECK(cond, "expected ", a, ", got ", b): throws ethead::Error.
#define ETHEAD_CHECK(cond, ...)                                        \
  do {                                                                 \
    if (!(cond)) throw ::ethead::Error(::ethead::StrCat(__VA_ARGS__)); \
  } while (0)

#define ETHEAD_FAIL(...) throw ::ethead::Error(::ethead::StrCat(__VA_ARGS__))

#endif  // ETHEAD_CORE_ERROR_H_
