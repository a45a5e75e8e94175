#pragma once
// tbb::parallel_for, plus the happens-before edges that ThreadSanitizer cannot see inside Debian's
// uninstrumented libtbb: the caller's writes before the loop reach every task, and every task's
// writes reach the caller after it. Tasks are not ordered among themselves, so races between them
// are still reported. Without TSan this is tbb::parallel_for.
#include <tbb/parallel_for.h>

#if defined(__SANITIZE_THREAD__)
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace fdml::detail {

template <class Index, class F>
void parallel_for(Index first, Index last, const F& f) {
#if defined(__SANITIZE_THREAD__)
  char before = 0, after = 0;
  __tsan_release(&before);
  tbb::parallel_for(first, last, [&](Index i) {
    __tsan_acquire(&before);
    f(i);
    __tsan_release(&after);
  });
  __tsan_acquire(&after);
#else
  tbb::parallel_for(first, last, f);
#endif
}

}  // namespace fdml::detail
