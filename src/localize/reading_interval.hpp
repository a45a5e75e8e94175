#pragma once
// The reading interval of one measurement, as the certified classifier uses it.
#include "cspace/enclosure.hpp"
#include "fdml/localize/localizer.hpp"

namespace fdml::detail {

/// The readings h may produce for `m`: [d − ε, d + ε] with ε = ε_abs + ε_rel·d, or
/// [max_range − ε_abs, ∞] for no return; ε and both ends rounded outward. Sets its own
/// RoundingGuard. Proof: proofs/04-completeness.md (C, step 3).
Reading reading_interval(const Measurement& m, const LocalizeOptions& o);

}  // namespace fdml::detail
