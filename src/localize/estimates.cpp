#include "localize/localizer_impl.hpp"

#include <atomic>

namespace fdml {
using namespace query;

// Each component: its certified box (index ranges, the θ range the complement of its largest
// circular gap), an estimate seeded by the best feasible voxel centre, then local least squares
// for the best refine_estimates of them; sorted by loss.
void Localizer::Impl::estimate_components(Result& res, const std::vector<Measurement>& rs, const LocalizeOptions& o,
                                          const Grid& grid, Clock::time_point deadline) const {
  const auto t3 = Clock::now();
  const BBox2& b = grid.box();
  const int n = res.resolution;
  const std::vector<int>& label = res.labels;
  struct Acc {
    double sx = 0, sy = 0, sc = 0, ss = 0;
    int i0 = INT32_MAX, i1 = -1, j0 = INT32_MAX, j1 = -1;
    std::vector<char> ks;
    std::size_t count = 0;
  };
  std::vector<Acc> acc(res.components);
  const double ct = 2 * std::numbers::pi / n;
  for (std::size_t v = 0; v < res.cloud.size(); ++v) {
    const VoxelIndex idx = VoxelCloud::index_of(res.cloud.keys()[v]);
    Acc& a = acc[label[v]];
    a.sx += grid.x_at(idx.i + 0.5);
    a.sy += grid.y_at(idx.j + 0.5);
    const double th = grid.theta_at(idx.k + 0.5);
    a.sc += std::cos(th);
    a.ss += std::sin(th);
    a.i0 = std::min(a.i0, idx.i);
    a.i1 = std::max(a.i1, idx.i);
    a.j0 = std::min(a.j0, idx.j);
    a.j1 = std::max(a.j1, idx.j);
    if (a.ks.empty()) a.ks.assign(n, 0);
    a.ks[idx.k] = 1;
    ++a.count;
  }
  res.estimates.resize(res.components);
  for (int c = 0; c < res.components; ++c) {
    Acc& a = acc[c];
    Estimate& e = res.estimates[c];
    e.voxels = a.count;
    e.component = c;
    // θ extent: the complement of the largest circular gap of empty θ cells.
    int best_gap = 0, gap_end = 0, run = 0;
    for (int k = 0; k < 2 * n; ++k) {
      if (a.ks[k % n]) run = 0;
      else if (++run > best_gap) {
        best_gap = std::min(run, n);
        gap_end = k % n;
      }
    }
    int k_first, k_count;
    if (best_gap == 0) {
      k_first = 0;
      k_count = n;
    } else {
      k_first = (gap_end + 1) % n;
      k_count = n - best_gap;
    }
    const double th0 = -std::numbers::pi + k_first * ct;
    e.box = {b.xmin + a.i0 * b.width() / n, b.xmin + (a.i1 + 1) * b.width() / n,
             b.ymin + a.j0 * b.height() / n, b.ymin + (a.j1 + 1) * b.height() / n, th0, th0 + k_count * ct};
    e.pose = {a.sx / a.count, a.sy / a.count, std::atan2(a.ss, a.sc)};  // centre, circular mean in θ
  }
  // Seed each component's estimate with the best of its centre and (a sample of) its voxel
  // centres: a long or curved component's centre can sit far from where the readings fit.
  std::vector<std::vector<std::uint32_t>> members(res.components);
  for (std::size_t v = 0; v < res.cloud.size(); ++v) members[label[v]].push_back(static_cast<std::uint32_t>(v));
  const std::size_t per_component =
      std::max<std::size_t>(8, 20000 / std::max<std::size_t>(1, static_cast<std::size_t>(res.components)));
  // Compass search inside a component's box: each axis a step either way, steps halved when no
  // move is `better`, until `done`, or until the steps are a thousandth of the first (finer moves
  // are Levenberg–Marquardt's).
  constexpr int kHalvings = 10;
  auto in_box = [](Pose<double>& t, const std::array<double, 6>& box) {
    if (t.x < box[0] || t.x > box[1] || t.y < box[2] || t.y > box[3]) return false;
    const double dth = angle_difference(t.theta, box[4]);
    if ((dth < 0 ? dth + 2 * std::numbers::pi : dth) > box[5] - box[4]) return false;
    t.theta = wrap_angle(t.theta);
    return true;
  };
  auto compass_search = [&](Pose<double> q, const std::array<double, 6>& box, std::array<double, 3> step,
                            int iterations, auto&& better, auto&& done) {
    // `better` accepts only a strict improvement of a function of the pose, so the pose the
    // search just left is never better: a move that lands on it exactly is not asked.
    Pose<double> left{NAN, NAN, NAN};
    for (int it = 0, halved = 0; it < iterations && halved < kHalvings && !done(); ++it) {
      bool improved = false;
      for (int axis = 0; axis < 3; ++axis)
        for (int sgn = -1; sgn <= 1; sgn += 2) {
          Pose<double> t = q;
          double* v = axis == 0 ? &t.x : axis == 1 ? &t.y : &t.theta;
          *v += sgn * step[axis];
          if (!in_box(t, box)) continue;
          if (t.x == left.x && t.y == left.y && t.theta == left.theta) continue;
          if (better(t)) {
            left = q;
            q = t;
            improved = true;
          }
        }
      if (!improved) {
        for (double& s : step) s *= 0.5;
        ++halved;
      }
    }
    return q;
  };
  // A thin component along a wall may have no feasible voxel centre: a search in its box on the
  // distance outside W finds a pose in a sliver that samples miss; failing that, the centre.
  auto feasible_in_box = [&](const Pose<double>& from, const std::array<double, 6>& box) {
    double out = outside_by(from, rs);
    const Pose<double> q = compass_search(
        from, box, {0.25 * (box[1] - box[0]), 0.25 * (box[3] - box[2]), 0.25 * (box[5] - box[4])}, 64,
        [&](const Pose<double>& t) {
          const double o = outside_by(t, rs);
          return o < out ? (out = o, true) : false;
        },
        [&] { return out == 0; });
    return out > 0 ? from : q;
  };
  // Feasibility is asked only of a pose that would improve the estimate.
  auto improves = [&](const Pose<double>& q, double& best) {
    const double l = loss(q, rs);
    if (!(l < best) || !feasible(q, rs)) return false;
    best = l;
    return true;
  };
  // The loss is not convex (h jumps at every edge a ray grazes): local least squares starts from
  // each component's few best voxel centres, not only from the best. Searching fewer of them (one
  // per voxel, or only the best three after a coarse search of all) missed exact fits on the floor
  // plan and on the depot (Localizer.EstimatesReachTheTruthPastAGrazedEdge), where a voxel that a
  // grazed edge cuts holds several minima.
  constexpr std::size_t kStarts = 8;
  constexpr int kMultiStart = 8;  // components, best first, that get every start
  struct Start {
    double loss;
    Pose<double> pose;
  };
  std::vector<std::vector<Start>> starts(res.components);
  // The time budget covers the estimates too: a map of many edges and a cloud of many components
  // (a campus of look-alike buildings) would otherwise search for minutes after it ran out.
  std::atomic<int> unsearched{0};
  auto out_of_time = [&] { return Clock::now() > deadline; };
  detail::parallel_for(0, res.components, [&](int c) {
    Estimate& e = res.estimates[c];
    const Pose<double> centre = e.pose;
    if (out_of_time()) {
      e.loss = loss(centre, rs);
      ++unsearched;
      return;
    }
    e.loss = INFINITY;
    improves(centre, e.loss);
    const auto& mem = members[c];
    const std::size_t stride = std::max<std::size_t>(1, mem.size() / per_component);
    // A small component's voxels are sampled at 3 × 3 × 3 points each: a voxel that a grazed edge
    // cuts may have its fit off its centre, and the cloud may keep only that voxel.
    const int sub = mem.size() * 27 <= std::min<std::size_t>(per_component, 512) ? 3 : 1;
    auto& best = starts[c];
    for (std::size_t t = 0, point = 0; t < mem.size(); point = (point + 1) % (sub * sub * sub), t += point == 0 ? stride : 0) {
      const VoxelIndex idx = VoxelCloud::index_of(res.cloud.keys()[mem[t]]);
      auto at = [&](int p) { return (p + 0.5) / sub; };
      const int a = static_cast<int>(point) % sub, b = static_cast<int>(point) / sub % sub, d = static_cast<int>(point) / (sub * sub);
      const Pose<double> q{grid.x_at(idx.i + at(a)), grid.y_at(idx.j + at(b)), grid.theta_at(idx.k + at(d))};
      const double l = loss(q, rs);
      if (best.size() == kStarts && !(l < best.back().loss)) continue;
      if (!feasible(q, rs)) continue;
      if (best.size() == kStarts) best.pop_back();
      best.insert(std::upper_bound(best.begin(), best.end(), l, [](double a, const Start& b) { return a < b.loss; }),
                  Start{l, q});
    }
    if (!best.empty() && best.front().loss < e.loss) {
      e.loss = best.front().loss;
      e.pose = best.front().pose;
    }
    if (std::isinf(e.loss)) {
      e.pose = feasible_in_box(centre, e.box);
      e.loss = loss(e.pose, rs);
    }
  });
  // Where every ray keeps hitting the same edges the loss is smooth, and Levenberg–Marquardt steps
  // (Jacobian by central differences) reach its minimum, where axis steps crawl along a slanted
  // valley. A step is taken only when it lowers the loss at a feasible pose inside the box.
  auto levenberg_marquardt = [&](Pose<double> q, double& l, const std::array<double, 6>& box) {
    const std::size_t k = rs.size();
    auto residuals = [&](const Pose<double>& t, std::vector<double>& r) {
      for (std::size_t i = 0; i < k; ++i) r[i] = residual(t, rs[i]);
    };
    std::vector<double> r(k), rp(k), rm(k), J(3 * k);
    constexpr double kStep = 1e-6;  // m and rad: far below a voxel, far above rounding
    double lambda = 1e-3;
    for (int it = 0; it < 20 && lambda < 1e6 && l > 0; ++it) {
      residuals(q, r);
      for (int a = 0; a < 3; ++a) {
        Pose<double> p = q, m = q;
        (a == 0 ? p.x : a == 1 ? p.y : p.theta) += kStep;
        (a == 0 ? m.x : a == 1 ? m.y : m.theta) -= kStep;
        residuals(p, rp);
        residuals(m, rm);
        for (std::size_t i = 0; i < k; ++i) J[a * k + i] = (rp[i] - rm[i]) / (2 * kStep);
      }
      double A[3][3] = {}, g[3] = {};
      for (int a = 0; a < 3; ++a) {
        for (std::size_t i = 0; i < k; ++i) g[a] += J[a * k + i] * r[i];
        for (int c = 0; c < 3; ++c)
          for (std::size_t i = 0; i < k; ++i) A[a][c] += J[a * k + i] * J[c * k + i];
      }
      bool stepped = false;
      while (!stepped && lambda < 1e6) {
        double M[3][3], b[3];
        for (int a = 0; a < 3; ++a) {
          for (int c = 0; c < 3; ++c) M[a][c] = A[a][c];
          M[a][a] += lambda * A[a][a] + 1e-12;
          b[a] = -g[a];
        }
        // Cramer's rule on the 3 × 3 system.
        auto det3 = [](double m[3][3]) {
          return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
                 m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        };
        const double d = det3(M);
        double delta[3] = {0, 0, 0};
        for (int a = 0; a < 3 && d != 0; ++a) {
          double Ma[3][3];
          for (int row = 0; row < 3; ++row)
            for (int c = 0; c < 3; ++c) Ma[row][c] = c == a ? b[row] : M[row][c];
          delta[a] = det3(Ma) / d;
        }
        Pose<double> t{q.x + delta[0], q.y + delta[1], q.theta + delta[2]};
        const double before = l;
        if (d != 0 && std::isfinite(delta[0] + delta[1] + delta[2]) && in_box(t, box) && improves(t, l)) {
          q = t;
          lambda = std::max(lambda / 4, 1e-9);
          stepped = true;
          if (before - l <= 1e-12 * before) return q;  // converged to rounding
        } else {
          lambda *= 8;
        }
      }
    }
    return q;
  };
  // Local least squares (compass search inside the component's box, then Levenberg–Marquardt) for
  // the best candidates.
  std::vector<int> order(res.components);
  for (int c = 0; c < res.components; ++c) order[c] = c;
  std::sort(order.begin(), order.end(), [&](int x, int y) { return res.estimates[x].loss < res.estimates[y].loss; });
  const int nref = std::min<int>(o.refine_estimates, res.components);
  // A start's search depends on no other's, so each is a task of its own: one component's starts
  // (the usual answer has one) share the threads. The best result wins, the earliest start on ties,
  // whatever the thread count.
  struct Search {
    int r;
    const Start* start;
    double loss;
    Pose<double> pose;
    bool done;
  };
  std::vector<Search> searches;
  for (int r = 0; r < nref; ++r) {
    const Estimate& e = res.estimates[order[r]];
    auto& from = starts[order[r]];
    if (from.empty() || from.front().loss > e.loss) from.insert(from.begin(), Start{e.loss, e.pose});
    if (r >= kMultiStart) from.resize(1);  // far down the ranking, one start is enough
    for (const Start& start : from) searches.push_back({r, &start, INFINITY, {}, false});
  }
  detail::parallel_for(std::size_t{0}, searches.size(), [&](std::size_t j) {
    Search& sr = searches[j];
    if (out_of_time()) return;
    const Estimate& e = res.estimates[order[sr.r]];
    sr.loss = sr.start->loss;
    sr.pose = compass_search(sr.start->pose, e.box, {0.5 * b.width() / n, 0.5 * b.height() / n, 0.5 * ct}, 24,  // half a voxel
                             [&](const Pose<double>& t) { return improves(t, sr.loss); }, [] { return false; });
    sr.done = true;
  });
  std::vector<char> refined(nref, 0);
  for (const Search& sr : searches) {
    Estimate& e = res.estimates[order[sr.r]];
    refined[sr.r] |= sr.done;
    if (sr.done && sr.loss < e.loss) {
      e.loss = sr.loss;
      e.pose = sr.pose;
    }
  }
  const auto unrefined = std::count(refined.begin(), refined.end(), 0);
  detail::parallel_for(0, std::min(nref, kMultiStart), [&](int r) {
    Estimate& e = res.estimates[order[r]];
    if (refined[r] && !out_of_time()) e.pose = levenberg_marquardt(e.pose, e.loss, e.box);
  });
  std::stable_sort(res.estimates.begin(), res.estimates.end(),
                   [](const Estimate& x, const Estimate& y) { return x.loss < y.loss; });
  if (unsearched > 0 || unrefined > 0)
    res.message = "time budget of " + format_ms(o.time_budget_ms) + " ms exceeded while estimating: " +
                  std::to_string(unsearched.load()) + " of " + std::to_string(res.components) +
                  " components keep their centres, and " + std::to_string(unrefined) + " of the " +
                  std::to_string(nref) + " best are not refined (the cloud is complete)";
  res.timing.estimates_ms = ms_since(t3);
}

}  // namespace fdml
