#pragma once
// OpenCL backend of the heuristic's dense corner sampling (DESIGN §2: a backend of cspace's
// dense sampler, selected at run time). Heuristic only: the kernel rounds to nearest.
#include <memory>
#include <string>
#include <vector>

#include "fdml/geometry/types.hpp"

namespace fdml::detail {

/// Ray lengths from every corner (i, j, k) of an m × m × m lattice: origin (xs[i], ys[j]) +
/// offsets[k], direction dirs[k]; corners with `valid[i·m + j] == 0` get −1. Brute force over all
/// edges per corner, in double, FP_CONTRACT off. A corner whose first hit may be a near-tie (within
/// 1e-9 of an edge's end point, or a nearly parallel edge) gets NaN: the caller decides it exactly.
class OpenClCornerSampler {
 public:
  /// \throws Error if no OpenCL platform with a double-precision device is available.
  OpenClCornerSampler();
  ~OpenClCornerSampler();
  std::vector<double> sample(const std::vector<Edge>& edges, const std::vector<double>& xs,
                             const std::vector<double>& ys, const std::vector<Point2>& offsets,
                             const std::vector<Point2>& dirs, const std::vector<unsigned char>& valid) const;
  std::string device_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Whether the build has OpenCL and a usable device (never throws).
bool opencl_available();

}  // namespace fdml::detail
