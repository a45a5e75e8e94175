#pragma once
// Marks of the items one query has visited, cleared in O(1) per query (an epoch counter): a query
// over buckets that share items (edges in several cells) visits each item once.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace fdml::detail {

class VisitMarks {
 public:
  /// Starts a query over items 0 … n − 1.
  void begin(std::size_t n) {
    if (stamp_.size() < n) stamp_.assign(n, 0), epoch_ = 0;
    if (++epoch_ == 0) std::fill(stamp_.begin(), stamp_.end(), 0), epoch_ = 1;
  }
  /// True the first time item i is seen in this query.
  bool first(std::size_t i) {
    if (stamp_[i] == epoch_) return false;
    stamp_[i] = epoch_;
    return true;
  }

 private:
  std::vector<std::uint32_t> stamp_;
  std::uint32_t epoch_ = 0;
};

}  // namespace fdml::detail
