#pragma once
// Decimal numbers in map files, whatever the process locale (std::from_chars, not strtod).
#include <charconv>
#include <limits>

namespace fdml::detail {

/// Parses a double at [first, last): an optional '+' or '-', then what std::from_chars takes
/// (decimal, exponent, "nan", "inf"). Returns the end of the number, or `first` when there is none.
inline const char* parse_number(const char* first, const char* last, double& out) {
  const char* p = first;
  if (p != last && *p == '+' && p + 1 != last && *(p + 1) != '-' && *(p + 1) != '+') ++p;
  const auto [end, ec] = std::from_chars(p, last, out);
  if (ec == std::errc::invalid_argument) return first;
  if (ec == std::errc::result_out_of_range) {
    // As strtod: too large is an infinity (the readers report a non-finite coordinate), too
    // small is zero; a negative exponent tells which.
    bool tiny = false;
    for (const char* q = p; q != end; ++q)
      if ((*q == 'e' || *q == 'E') && q + 1 != end && *(q + 1) == '-') tiny = true;
    const double magnitude = tiny ? 0.0 : std::numeric_limits<double>::infinity();
    out = *p == '-' ? -magnitude : magnitude;
  }
  return end;
}

}  // namespace fdml::detail
