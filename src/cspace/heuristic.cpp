#include "cspace/heuristic.hpp"

#include "common/parallel.hpp"

#include <tbb/parallel_for.h>

#include <cmath>
#include <limits>

#include "fdml/cloud/voxel_cloud.hpp"
#include "fdml/error.hpp"
#ifdef FDML_HAVE_OPENCL
#include "opencl/corner_sampler.hpp"
#endif

namespace fdml::detail {
namespace {

// Corner flags: bit 0 = value ≥ lo, bit 1 = value ≤ hi; 0 = not evaluated or invalid.
constexpr std::uint8_t kGe = 1, kLe = 2;

// Flag arrays are indexed (i, j, k) with k fastest, so every pass below ORs whole contiguous rows
// (which the compiler vectorises) instead of gathering 27 neighbours per voxel.

// 26-neighbour dilation of an n³ flag array as three 1D passes (θ wraps, x and y clamp).
void dilate(int n, const std::vector<std::uint8_t>& src, std::vector<std::uint8_t>& dst, std::vector<std::uint8_t>& tmp) {
  const std::size_t row = n, plane = static_cast<std::size_t>(n) * n;
  dst.resize(src.size());
  tmp.resize(src.size());
  detail::parallel_for(0, n, [&](int i) {
    for (int j = 0; j < n; ++j) {
      const std::uint8_t* a = &src[i * plane + j * row];
      std::uint8_t* d = &tmp[i * plane + j * row];
      for (int k = 1; k + 1 < n; ++k) d[k] = a[k - 1] | a[k] | a[k + 1];
      d[0] = a[n - 1] | a[0] | a[std::min(1, n - 1)];
      d[n - 1] = a[n - 2] | a[n - 1] | a[0];
    }
  });
  detail::parallel_for(0, n, [&](int i) {
    for (int j = 0; j < n; ++j) {
      std::uint8_t* d = &dst[i * plane + j * row];
      const std::uint8_t* c = &tmp[i * plane + j * row];
      const std::uint8_t* lo = j > 0 ? c - row : c;
      const std::uint8_t* hi = j + 1 < n ? c + row : c;
      for (int k = 0; k < n; ++k) d[k] = lo[k] | c[k] | hi[k];
    }
  });
  detail::parallel_for(0, n, [&](int i) {
    const std::uint8_t* c = &dst[i * plane];
    const std::uint8_t* lo = i > 0 ? c - plane : c;
    const std::uint8_t* hi = i + 1 < n ? c + plane : c;
    std::uint8_t* d = &tmp[i * plane];
    for (std::size_t v = 0; v < plane; ++v) d[v] = lo[v] | c[v] | hi[v];
  });
  dst.swap(tmp);
}

// out[i][j][k] = OR of in over the 2×2×2 block at (i + {0,1}, j + {0,1}, k + {0,1}): from the
// (n+1)³ corners to the n³ voxels. `to_voxels` false goes the other way (voxels to the corners
// they touch), treating out-of-range voxels as 0.
void block_or(int n, bool to_voxels, const std::vector<std::uint8_t>& in, std::vector<std::uint8_t>& out,
              std::vector<std::uint8_t>& tmp) {
  const int ni = to_voxels ? n + 1 : n, no = to_voxels ? n : n + 1;
  const std::size_t ri = ni, pi = static_cast<std::size_t>(ni) * ni, ro = no, po = static_cast<std::size_t>(no) * no;
  // Pass 1 (k) and 2 (j) into tmp shaped [ni][no][no]; pass 3 (i) into out [no][no][no].
  tmp.resize(static_cast<std::size_t>(ni) * po);
  out.resize(static_cast<std::size_t>(no) * po);
  auto pair = [&](const std::uint8_t* a, std::size_t stride, int count, int len, std::uint8_t* d) {
    // d[x] = a[x−1] | a[x] (voxels→corners) or a[x] | a[x+1] (corners→voxels) along one axis.
    for (int x = 0; x < len; ++x) {
      const std::uint8_t lo = to_voxels ? a[x * stride] : (x > 0 ? a[(x - 1) * stride] : 0);
      const std::uint8_t hi = to_voxels ? a[(x + 1) * stride] : (x < count ? a[x * stride] : 0);
      d[x] = lo | hi;
    }
  };
  detail::parallel_for(0, ni, [&](int i) {
    thread_local std::vector<std::uint8_t> krow;
    krow.resize(static_cast<std::size_t>(ni) * no);
    for (int j = 0; j < ni; ++j) pair(&in[i * pi + j * ri], 1, ni, no, &krow[static_cast<std::size_t>(j) * no]);
    for (int k = 0; k < no; ++k) {
      std::uint8_t col[4096 + 2];
      std::uint8_t* c = col;
      std::vector<std::uint8_t> big;
      if (no > 4096) {
        big.resize(no);
        c = big.data();
      }
      pair(&krow[k], no, ni, no, c);
      for (int j = 0; j < no; ++j) tmp[i * po + j * ro + k] = c[j];
    }
  });
  detail::parallel_for(0, no, [&](int i) {
    for (std::size_t v = 0; v < po; ++v) {
      const std::uint8_t lo = to_voxels ? tmp[i * po + v] : (i > 0 ? tmp[(i - 1) * po + v] : 0);
      const std::uint8_t hi = to_voxels ? tmp[(i + 1) * po + v] : (i < ni ? tmp[i * po + v] : 0);
      out[i * po + v] = lo | hi;
    }
  });
}

}  // namespace

std::vector<std::uint64_t> classify_heuristic(const Workspace& w, const RayShooter& shooter, const Grid& grid,
                                              const std::vector<HeuristicReading>& readings,
                                              std::chrono::steady_clock::time_point deadline, HeuristicStats& stats,
                                              const OpenClCornerSampler* device) {
  const int n = grid.n(), m = n + 1;
  const std::size_t nv = static_cast<std::size_t>(n) * n * n, nc = static_cast<std::size_t>(m) * m * m;
  FDML_ASSERT(!readings.empty());
  auto vid = [n](int i, int j, int k) { return (static_cast<std::size_t>(i) * n + j) * n + k; };
  auto cid = [m](int i, int j, int k) { return (static_cast<std::size_t>(i) * m + j) * m + k; };

  // Where each xy-corner lies (exact point location), once.
  std::vector<std::uint8_t> inside(static_cast<std::size_t>(m) * m);
  detail::parallel_for(0, m, [&](int i) {
    for (int j = 0; j < m; ++j)
      inside[static_cast<std::size_t>(i) * m + j] = static_cast<std::uint8_t>(w.locate({grid.x_at(i), grid.y_at(j)}));
  });

  std::atomic<std::uint64_t> rays{0};
  std::atomic<bool> abort{false};
  // Per reading, the sensor offset and heading direction for every θ corner (no trig in the loop).
  struct Trig {
    std::vector<Point2> offset, dir;
  };
  std::vector<Trig> trig(readings.size());
  for (std::size_t r = 0; r < readings.size(); ++r)
    for (int k = 0; k < m; ++k) {
      const double th = grid.theta_at(k), c = std::cos(th), s = std::sin(th);
      const Motion<double>& g = readings[r].motion;
      trig[r].offset.push_back({g.dx * c - g.dy * s, g.dx * s + g.dy * c});
      trig[r].dir.push_back({std::cos(th + g.dtheta), std::sin(th + g.dtheta)});
    }
  // Flags of one corner. `device_h` is a value from the OpenCL sampler, or NaN: shoot exactly
  // (also the device's answer for near-ties).
  auto sample = [&](std::size_t r, int ci, int cj, int ck,
                    double device_h = std::numeric_limits<double>::quiet_NaN()) -> std::uint8_t {
    const auto where = static_cast<Location>(inside[static_cast<std::size_t>(ci) * m + cj]);
    if (where == Location::Outside) return 0;
    const Point2 off = trig[r].offset[ck];
    const Point2 p{grid.x_at(ci) + off.x, grid.y_at(cj) + off.y};
    const bool moved = off.x != 0 || off.y != 0;
    if (moved && w.locate(p) == Location::Outside) return 0;
    // A ray from a point of ∂W has length 0 (RayShooter's convention) whatever its direction.
    const double h = !moved && where == Location::Boundary ? 0.0
                     : !std::isnan(device_h)               ? device_h
                                                           : shooter.shoot(p, trig[r].dir[ck]).distance;
    return (h >= readings[r].lo ? kGe : 0) | (h <= readings[r].hi ? kLe : 0);
  };
  auto straddles = [](std::uint8_t any, const HeuristicReading& rd) {
    return (any & kGe) && (std::isinf(rd.hi) || (any & kLe));  // "no return": some corner ≥ lo
  };

  // Flags per voxel and per corner. S_i matters only on dilate(candidates) ("needed"), so only the
  // corners of needed voxels are sampled: the result equals sampling the whole grid.
  std::vector<std::uint8_t> candidate(nv, 1), needed(nv), straddle(nv), grown(nv), scratch(nv), corner(nc);
  std::vector<std::uint8_t> corner_needed, corner_tmp, any_corner;
  for (std::size_t r = 0; r < readings.size() && !abort; ++r) {
    const HeuristicReading& rd = readings[r];
    if (r == 0) std::fill(needed.begin(), needed.end(), 1);
    else dilate(n, candidate, needed, scratch);
    if (r > 0) block_or(n, false, needed, corner_needed, corner_tmp);
#ifdef FDML_HAVE_OPENCL
    if (device) {
      // Every corner on the device; validity and the boundary rule as on the CPU path.
      std::vector<double> xs(m), ys(m);
      std::vector<unsigned char> valid(static_cast<std::size_t>(m) * m);
      for (int a = 0; a < m; ++a) {
        xs[a] = grid.x_at(a);
        ys[a] = grid.y_at(a);
      }
      for (std::size_t c = 0; c < valid.size(); ++c) valid[c] = static_cast<Location>(inside[c]) != Location::Outside;
      const std::vector<double> h = device->sample(w.edges(), xs, ys, trig[r].offset, trig[r].dir, valid);
      rays += nc;
      detail::parallel_for(0, m, [&](int ci) {
        for (int cj = 0; cj < m; ++cj)
          for (int ck = 0; ck < m; ++ck) corner[cid(ci, cj, ck)] = sample(r, ci, cj, ck, h[cid(ci, cj, ck)]);
      });
    } else
#endif
    detail::parallel_for(0, m, [&](int ci) {
      if (std::chrono::steady_clock::now() > deadline) abort = true;
      if (abort.load(std::memory_order_relaxed)) return;
      std::uint64_t local = 0;
      for (int cj = 0; cj < m; ++cj) {
        if (static_cast<Location>(inside[static_cast<std::size_t>(ci) * m + cj]) == Location::Outside) {
          std::fill_n(&corner[cid(ci, cj, 0)], m, 0);
          continue;
        }
        for (int ck = 0; ck < m; ++ck) {
          std::uint8_t f = 0;
          if (r == 0 || corner_needed[cid(ci, cj, ck)]) {
            f = sample(r, ci, cj, ck);
            ++local;
          }
          corner[cid(ci, cj, ck)] = f;
        }
      }
      rays += local;
    });
    block_or(n, true, corner, any_corner, corner_tmp);
    detail::parallel_for(std::size_t{0}, nv, [&](std::size_t v) {
      straddle[v] = needed[v] && straddles(any_corner[v], rd);
    });
    dilate(n, straddle, grown, scratch);
    detail::parallel_for(std::size_t{0}, nv, [&](std::size_t v) { candidate[v] &= grown[v]; });
  }
  stats.corners = rays.load();
  stats.budget_exceeded = abort.load();
  std::vector<std::uint64_t> keys;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k)
        if (candidate[vid(i, j, k)]) keys.push_back(VoxelCloud::key_of(i, j, k));
  return keys;
}

}  // namespace fdml::detail
