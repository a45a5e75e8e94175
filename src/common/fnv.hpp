#pragma once
// FNV-1a, 64 bits: the checksums and keys of the map index's cache files.
#include <cstdint>
#include <cstring>
#include <type_traits>

namespace fdml::detail {

struct Fnv {
  std::uint64_t h = 1469598103934665603ull;
  void bytes(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    std::size_t i = 0;
    // Eight bytes a step over the bulk: a checksum of tens of megabytes in a few milliseconds.
    for (; i + 8 <= n; i += 8) {
      std::uint64_t w;
      std::memcpy(&w, c + i, 8);
      h = (h ^ w) * 1099511628211ull;
    }
    for (; i < n; ++i) h = (h ^ c[i]) * 1099511628211ull;
  }
  template <class T>
  void value(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes(&v, sizeof v);
  }
};

}  // namespace fdml::detail
