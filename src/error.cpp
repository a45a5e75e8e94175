#include "fdml/error.hpp"

namespace fdml {

void assertion_failed(const char* expr, const char* file, int line) {
  throw InternalError(std::string("internal error: assertion '") + expr + "' failed at " + file +
                      ":" + std::to_string(line));
}

}  // namespace fdml
