#include "ethead/core/error.h"

namespace ethead {

Error::Error(std::string message) : message_(std::move(message)) { Rebuild(); }

Error& Error::AddContext(std::string context) {
  context_.push_back(std::move(context));
  Rebuild();
  return *this;
}

void Error::Rebuild() {
  full_.clear();
  for (auto it = context_.rbegin(); it != context_.rend(); ++it) {
    full_ += *it;
    full_ += ": ";
  }
  full_ += message_;
}

}  // namespace ethead
