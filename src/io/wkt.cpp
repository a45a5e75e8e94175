#include <cctype>
#include <cmath>
#include <cstdlib>

#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "io/number.hpp"

namespace fdml {
namespace {

class WktParser {
 public:
  WktParser(const std::string& text, const std::string& name) : s_(text), name_(name) {}

  Workspace parse() {
    skip_ws();
    expect_word("POLYGON");
    skip_ws();
    if (peek_word("EMPTY")) fail("empty POLYGON");
    expect('(');
    std::vector<Ring> rings;
    RingSource src;
    src.file = name_;
    do {
      skip_ws();
      expect('(');
      rings.emplace_back();
      src.lines.emplace_back();
      do {
        skip_ws();
        src.lines.back().push_back(line_);
        Point2 p{number(), number()};
        rings.back().push_back(p);
        skip_ws();
      } while (accept(','));
      expect(')');
      skip_ws();
    } while (accept(','));
    expect(')');
    skip_ws();
    if (pos_ != s_.size()) fail("unexpected text after the polygon");
    return Workspace::from_rings(std::move(rings), src);
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw IoError(name_ + ":" + std::to_string(line_) + ": " + why);
  }
  void skip_ws() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) {
      if (s_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  bool accept(char c) {
    skip_ws();
    if (pos_ < s_.size() && s_[pos_] == c) {
      ++pos_;
      return true;
    }
    return false;
  }
  void expect(char c) {
    if (!accept(c)) fail(std::string("expected '") + c + "'");
  }
  bool peek_word(const char* w) {
    std::size_t i = 0;
    for (; w[i]; ++i)
      if (pos_ + i >= s_.size() || std::toupper(static_cast<unsigned char>(s_[pos_ + i])) != w[i]) return false;
    return true;
  }
  void expect_word(const char* w) {
    if (!peek_word(w)) fail(std::string("expected '") + w + "' (only WKT POLYGON is supported)");
    pos_ += std::char_traits<char>::length(w);
  }
  double number() {
    skip_ws();
    const char* begin = s_.c_str() + pos_;
    double v = 0;
    const char* end = detail::parse_number(begin, s_.c_str() + s_.size(), v);
    if (end == begin) fail("expected a number");
    pos_ += static_cast<std::size_t>(end - begin);
    if (!std::isfinite(v)) fail("non-finite coordinate (NaN or infinity)");
    return v;
  }

  const std::string& s_;
  const std::string& name_;
  std::size_t pos_ = 0;
  int line_ = 1;
};

}  // namespace

Workspace parse_wkt(const std::string& text, const std::string& name) {
  return WktParser(text, name).parse();
}

Workspace read_wkt(const std::string& path) { return parse_wkt(read_text_file(path), path); }

}  // namespace fdml
