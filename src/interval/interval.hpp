#pragma once
/// \file
/// Outward-rounded interval arithmetic (CGAL::Interval_nt<false>) and the rounding guard it
/// needs. Not part of the light public API: it includes a CGAL header.
#include <CGAL/Interval_nt.h>

#include <cfenv>
#include <xmmintrin.h>

namespace fdml {

/// Interval with outward rounding; valid only while a RoundingGuard is alive on this thread.
using Interval = CGAL::Interval_nt<false>;

/// Sets upward rounding and clears flush-to-zero / denormals-are-zero on this thread, restoring
/// both on destruction. Hold one inside each TBB task: the rounding mode is per thread and TBB
/// does not carry it into tasks; a -ffast-math library in the process can set FTZ/DAZ.
/// Proof: proofs/01-floating-point.md (F3, F1).
class RoundingGuard {
 public:
  RoundingGuard() : csr_(_mm_getcsr()), round_(std::fegetround()) {
    std::fesetround(FE_UPWARD);
    _mm_setcsr((_mm_getcsr() & ~kFtzDaz));
  }
  ~RoundingGuard() {
    std::fesetround(round_);
    _mm_setcsr(csr_);
  }
  RoundingGuard(const RoundingGuard&) = delete;
  RoundingGuard& operator=(const RoundingGuard&) = delete;

 private:
  static constexpr unsigned kFtzDaz = 0x8040;  // MXCSR bits FZ (15) and DAZ (6)
  unsigned csr_;
  int round_;
};

/// Checks that, under a RoundingGuard on the calling thread, additions and divisions round
/// upward and subnormals survive. \throws InternalError if not. Proof: proofs/01-floating-point.md (F3).
void rounding_self_test();

/// From its first call on, every thread that joins oneTBB's arena runs rounding_self_test() as it
/// joins (a scheduler observer: a parallel_for of a few tasks need not reach each worker); this
/// call runs it on the calling thread and \throws InternalError if any thread so far failed it.
/// Proof: proofs/01-floating-point.md (F3).
void check_rounding_on_every_thread();

/// Whether rounding_self_test() has passed on the calling thread through the above (for tests).
bool rounding_checked_on_this_thread();

}  // namespace fdml
