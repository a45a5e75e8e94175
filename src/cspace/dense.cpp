#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "common/parallel.hpp"
#include "cspace/refine.hpp"

namespace fdml::detail {

std::vector<std::uint64_t> classify_dense(const Problem& p) {
  const int n = p.grid->n();
  tbb::enumerable_thread_specific<std::vector<std::uint64_t>> found;
  detail::parallel_for(0, n, [&](int i) {
    RoundingGuard guard;
    const std::vector<const std::vector<std::uint32_t>*> in(p.lists(), nullptr);
    std::vector<std::vector<std::uint32_t>> out;
    auto& local = found.local();
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        std::uint32_t excluded = 0;
        if (classify_box(p, Box{i, i + 1, j, j + 1, k, k + 1}, in, out, excluded, nullptr))
          local.push_back(voxel_key(i, j, k));
      }
  });
  std::vector<std::uint64_t> keys;
  for (auto& v : found) keys.insert(keys.end(), v.begin(), v.end());
  std::sort(keys.begin(), keys.end());
  return keys;
}

}  // namespace fdml::detail
