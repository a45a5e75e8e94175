#include <tbb/task_scheduler_observer.h>

#include <atomic>
#include <cfloat>
#include <string>

#include "fdml/error.hpp"
#include "interval/interval.hpp"

namespace fdml {

void rounding_self_test() {
  RoundingGuard guard;
  // volatile keeps the compiler from folding these at compile time.
  volatile double one = 1.0, tiny = 1e-300, three = 3.0, dmin = DBL_MIN;
  const bool up = one + tiny > 1.0 && -((-one) - tiny) == 1.0;
  const Interval third = Interval(one) / Interval(three);
  const bool encloses = third.inf() < third.sup() && third.inf() * 3.0 <= 1.0;
  volatile double half_min = dmin * 0.5;
  const bool subnormal = half_min != 0.0 && half_min * 2.0 == DBL_MIN;
  if (!up || !encloses || !subnormal)
    throw InternalError(
        "rounding self-test failed: upward rounding or subnormal arithmetic is not honoured on this "
        "thread (was the library built with -ffast-math, or FTZ/DAZ forced?)");
}

namespace {

thread_local bool checked_here = false;

class RoundingObserver : public tbb::task_scheduler_observer {
 public:
  RoundingObserver() { observe(true); }
  void on_scheduler_entry(bool) override {
    try {
      rounding_self_test();
      checked_here = true;
    } catch (const InternalError&) {
      failures_.fetch_add(1, std::memory_order_relaxed);
    }
  }
  int failures() const { return failures_.load(std::memory_order_relaxed); }

 private:
  std::atomic<int> failures_{0};
};

}  // namespace

void check_rounding_on_every_thread() {
  // Never destroyed: it observes to the end of the process (and its TBB proxy stays reachable
  // for LeakSanitizer).
  static RoundingObserver* const observer = new RoundingObserver;
  rounding_self_test();
  checked_here = true;
  if (const int n = observer->failures(); n > 0)
    throw InternalError("rounding self-test failed on " + std::to_string(n) +
                        " worker thread(s): upward rounding or subnormal arithmetic is not honoured there");
}

bool rounding_checked_on_this_thread() { return checked_here; }

}  // namespace fdml
