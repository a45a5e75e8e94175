#pragma once
/// \file
/// The exception hierarchy of fdml. Every error raised on bad input derives from fdml::Error and
/// carries a one-line message that names the file (or field), the line where known, and the reason.
#include <stdexcept>
#include <string>

namespace fdml {

/// Base of all fdml errors. `exit_code()` is what the command-line tool returns for it.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
  virtual int exit_code() const noexcept { return 1; }
};

/// The polygon does not describe a valid workspace (self-intersection, holes outside, ...).
class InvalidWorkspace : public Error {
 public:
  using Error::Error;
  int exit_code() const noexcept override { return 3; }
};

/// A measurement or query parameter is malformed (NaN, negative distance, empty set, ...).
class InvalidMeasurement : public Error {
 public:
  using Error::Error;
  int exit_code() const noexcept override { return 4; }
};

/// A file cannot be read or parsed.
class IoError : public Error {
 public:
  using Error::Error;
  int exit_code() const noexcept override { return 2; }
};

/// A request would exceed a memory or size limit; raised before anything large is allocated.
class ResourceLimit : public Error {
 public:
  using Error::Error;
  int exit_code() const noexcept override { return 5; }
};

/// Broken internal invariant (a bug, not bad input). Raised by FDML_ASSERT, which stays on in
/// release builds.
class InternalError : public Error {
 public:
  using Error::Error;
  int exit_code() const noexcept override { return 70; }
};

[[noreturn]] void assertion_failed(const char* expr, const char* file, int line);

}  // namespace fdml

#define FDML_ASSERT(expr) \
  ((expr) ? static_cast<void>(0) : ::fdml::assertion_failed(#expr, __FILE__, __LINE__))
