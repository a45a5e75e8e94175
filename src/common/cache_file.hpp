#pragma once
// The header of fdml's cache files (the map index, the reach tables): magic, format, 4 bytes of
// padding, key, payload size and checksum, 40 bytes, so that the payload starts at a multiple of 8.
#include <cstdint>
#include <cstring>
#include <ostream>
#include <string>

#include "common/fnv.hpp"

namespace fdml::detail {

/// What a cache file is: its magic, its format (bumped when its contents change for the same
/// inputs), its name in "not an fdml …", and what a file of another key holds.
struct CacheKind {
  char magic[8];
  std::uint32_t format;
  const char* name;
  const char* other_key;
};

inline constexpr std::size_t kCacheHeader = 40;

/// The header for `payload`, then the payload.
inline void write_cache(std::ostream& out, const CacheKind& kind, std::uint64_t key, const std::string& payload) {
  Fnv sum;
  sum.bytes(payload.data(), payload.size());
  auto put = [&](const auto& v) { out.write(reinterpret_cast<const char*>(&v), sizeof v); };
  out.write(kind.magic, sizeof kind.magic);
  put(kind.format);
  put(std::uint32_t{0});
  put(key);
  put(static_cast<std::uint64_t>(payload.size()));
  put(sum.h);
  out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
}

/// Whether the `size` bytes are a cache file of this kind and key whose payload (from
/// kCacheHeader to the end) is whole and matches its checksum; false with the reason in `why`.
/// Damage anywhere is the checksum's to report, even where it also breaks the payload's layout.
inline bool check_cache(const unsigned char* bytes, std::size_t size, const CacheKind& kind, std::uint64_t key,
                        std::string& why) {
  auto header = [&](std::size_t at, auto& v) {
    if (at + sizeof v > size) return false;
    std::memcpy(&v, bytes + at, sizeof v);
    return true;
  };
  std::uint32_t format = 0;
  std::uint64_t file_key = 0, payload = 0, checksum = 0;
  if (size < sizeof kind.magic || std::memcmp(bytes, kind.magic, sizeof kind.magic) != 0)
    return why = std::string("not an fdml ") + kind.name, false;
  if (!header(8, format) || format != kind.format)
    return why = "cache format " + std::to_string(format) + ", this fdml reads " + std::to_string(kind.format), false;
  if (!header(16, file_key) || !header(24, payload) || !header(32, checksum))
    return why = "damaged: its header is cut short", false;
  if (file_key != key) return why = kind.other_key, false;
  if (payload != size - kCacheHeader) return why = "damaged: cut short, or with bytes after its end", false;
  Fnv sum;
  sum.bytes(bytes + kCacheHeader, payload);
  if (sum.h != checksum) return why = "damaged: its checksum does not match", false;
  return true;
}

}  // namespace fdml::detail
