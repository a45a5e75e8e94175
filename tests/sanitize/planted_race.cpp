// A deliberate data race inside detail::parallel_for tasks: scripts/sanitize requires TSan (with
// tests/sanitize/tsan.supp) to report it, so the suppressions cannot hide races in our code.
#include <cstdio>
#include <vector>

#include "common/parallel.hpp"

int main() {
  long shared = 0;
  std::vector<long> own(64);
  fdml::detail::parallel_for(0, 64, [&](int i) {
    own[i] = i;                                           // one slot per task: no race
    for (int k = 0; k < 100000; ++k) shared += k;         // every task: the planted race
  });
  long sum = 0;
  for (const long v : own) sum += v;
  std::printf("%ld %ld\n", sum, shared);
}
