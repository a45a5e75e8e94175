#include "localize/localizer_impl.hpp"

namespace fdml {
using namespace query;

std::vector<Motion<double>> default_candidates() {
  std::vector<Motion<double>> c;
  for (int k = 1; k < 24; ++k) c.push_back({0, 0, wrap_angle(k * std::numbers::pi / 12)});
  for (const double dx : {-0.25, -0.1, 0.1, 0.25})
    for (int k = 0; k < 24; ++k) c.push_back({dx, 0, wrap_angle(k * std::numbers::pi / 12)});
  return c;
}

SuggestResult Localizer::suggest_next(const Result& r, const std::vector<Motion<double>>& candidates,
                                      const SuggestOptions& o) const {
  const auto t0 = Clock::now();
  if (r.estimates.empty()) throw InvalidMeasurement("suggest: the result has no component to tell apart");
  if (candidates.empty()) throw InvalidMeasurement("suggest: no candidate motions");
  if (!(o.tolerance >= 0) || !std::isfinite(o.tolerance)) throw InvalidMeasurement("suggest: tolerance must be finite and >= 0");
  if (!(o.clearance >= 0) || !std::isfinite(o.clearance)) throw InvalidMeasurement("suggest: clearance must be finite and >= 0");
  if (o.max_hypotheses < 1 || o.max_hypotheses > kMaxHypotheses)
    throw InvalidMeasurement("suggest: max_hypotheses must be in 1.." + std::to_string(kMaxHypotheses) + ", found " +
                             std::to_string(o.max_hypotheses));
  check_resolution(r.resolution);
  impl_->check_cells(r.resolution);
  if (r.cloud.n() != r.resolution)
    throw InvalidMeasurement("suggest: the result's resolution (" + std::to_string(r.resolution) +
                             ") does not match its cloud's (" + std::to_string(r.cloud.n()) + ")");
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    const Motion<double>& g = candidates[i];
    if (!std::isfinite(g.dx) || !std::isfinite(g.dy) || !std::isfinite(g.dtheta))
      throw InvalidMeasurement("suggest: candidates[" + std::to_string(i) + "] has a non-finite value");
    if (std::abs(g.dx) > kMaxMotionStep || std::abs(g.dy) > kMaxMotionStep || std::abs(g.dtheta) > kMaxMotionTurn)
      throw InvalidMeasurement("suggest: candidates[" + std::to_string(i) + "] moves above 1e150 or turns above 1e6 rad");
  }
  SuggestResult out;
  // The heaviest components, each with its estimate and a spread of voxel centres.
  std::vector<int> order(r.estimates.size());
  for (std::size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int>(i);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return r.estimates[a].voxels > r.estimates[b].voxels; });
  order.resize(std::min<std::size_t>(order.size(), static_cast<std::size_t>(std::max(1, o.max_components))));
  out.components = order;
  const int m = static_cast<int>(order.size());
  // localize() keeps the labels; a Result built otherwise gets them computed here.
  int count = r.components;
  std::vector<int> computed;
  if (r.labels.size() != r.cloud.size()) computed = r.cloud.components(count);
  const std::vector<int>& label = computed.empty() ? r.labels : computed;
  std::vector<int> slot(count, -1);
  for (int c = 0; c < m; ++c)
    if (r.estimates[order[c]].component >= 0 && r.estimates[order[c]].component < count) slot[r.estimates[order[c]].component] = c;
  // Hypotheses of the truth: each component's estimate and voxel centres spread over it. Those
  // voxels (with the one nearest the estimate) predict, through the readings that keep them in
  // the localizer, what each component may read.
  const auto gd = impl_->grid_for(r.resolution);
  const Grid& grid = gd->grid;
  std::vector<std::vector<Pose<double>>> samples(m);
  std::vector<std::vector<VoxelIndex>> voxels(m);
  for (int c = 0; c < m; ++c) {
    const Pose<double>& e = r.estimates[order[c]].pose;
    samples[c].push_back(e);
  }
  // Prior of the truth: uniform over the voxels, times the likelihood of the estimate's residuals
  // at the scale that a voxel and the readings' tolerance allow (components that only the
  // voxel size keeps are unlikely to hold the truth, though they still count as left).
  const BBox2& bb = impl_->map.outer().bbox();
  const double half_voxel = 0.5 * std::hypot(bb.width(), bb.height()) / r.resolution;
  std::vector<double> weight(m), size(m);
  {
    const double scale = half_voxel + o.tolerance, k = std::max(1, r.readings);
    double total = 0, voxels_total = 0;
    for (int c = 0; c < m; ++c) {
      const Estimate& e = r.estimates[order[c]];
      voxels_total += size[c] = static_cast<double>(std::max<std::size_t>(1, e.voxels));
      total += weight[c] = size[c] * std::exp(-0.5 * e.loss / (k * scale * scale));
    }
    if (!(total > 0)) {  // every estimate far off (or no loss): the voxel counts alone
      weight = size;
      total = voxels_total;
    }
    for (double& w : weight) w /= total;
    for (double& v : size) v /= voxels_total;
  }

  std::vector<std::vector<std::size_t>> members(m);
  {
    for (std::size_t v = 0; v < r.cloud.size(); ++v)
      if (slot[label[v]] >= 0) members[slot[label[v]]].push_back(v);
    // The refined estimate may leave its component's voxels: the component's voxel nearest to it
    // stands for it.
    const int n = r.resolution;
    for (int c = 0; c < m; ++c) {
      const Pose<double>& e = samples[c][0];
      const VoxelIndex at{grid.cell_x(e.x), grid.cell_y(e.y), grid.cell_theta(e.theta)};
      VoxelIndex best = at;
      long best_d = LONG_MAX;
      for (const std::size_t v : members[c]) {
        const VoxelIndex x = VoxelCloud::index_of(r.cloud.keys()[v]);
        const long dk = std::min((x.k - at.k + n) % n, (at.k - x.k + n) % n);
        const long d = static_cast<long>(x.i - at.i) * (x.i - at.i) + static_cast<long>(x.j - at.j) * (x.j - at.j) + dk * dk;
        if (d < best_d) best_d = d, best = x;
        if (d == 0) break;
      }
      voxels[c].push_back(best);
    }
    const std::size_t per = std::max(1, o.samples_per_component);
    const double shared = std::min<double>(std::max(1, o.max_hypotheses), static_cast<double>(per) * m);
    for (int c = 0; c < m; ++c) {
      // Hypotheses (one ray each per candidate) go to the likely components; every component
      // keeps its estimate.
      const auto hypotheses = static_cast<std::size_t>(std::min<double>(per, std::round(shared * weight[c])));
      const std::size_t stride = std::max<std::size_t>(1, members[c].size() / per);
      for (std::size_t t = 0; t < members[c].size() && voxels[c].size() <= per; t += stride) {
        const VoxelIndex idx = VoxelCloud::index_of(r.cloud.keys()[members[c][t]]);
        voxels[c].push_back(idx);
        const Pose<double> q{grid.x_at(idx.i + 0.5), grid.y_at(idx.j + 0.5), grid.theta_at(idx.k + 0.5)};
        if (samples[c].size() <= hypotheses && impl_->shooter.locate({q.x, q.y}) == Location::Inside) samples[c].push_back(q);
      }
    }
  }
  // Groups and the inseparable sets use the estimates' readings: alike within
  // e = 2ε + two half voxel diagonals + r·(a heading cell).
  const double half_cell = std::numbers::pi / r.resolution;
  auto spread = [&](double v) { return 2 * o.tolerance + 2 * half_voxel + 2 * v * half_cell; };
  auto together = [&](const Suggestion& s, int a, int b) {
    const double ra = s.predicted[a][0], rb = s.predicted[b][0];
    return std::abs(ra - rb) <= spread(std::max(ra, rb));
  };
  // First the candidates that are new and keep the sensor inside the map, with clearance, for
  // every hypothesis; then the enclosure budget is shared among them.
  std::vector<char> allowed(candidates.size(), 0);
  std::vector<double> novelty(candidates.size(), INFINITY);
  // How far each hypothesis can go straight before a wall, once per direction of the moves
  // (the default moves share two): room[d][c][t] for direction d and samples[c][t].
  std::vector<double> directions;
  std::vector<std::size_t> direction_of(candidates.size(), 0);
  for (std::size_t ci = 0; ci < candidates.size(); ++ci) {
    const Motion<double>& g = candidates[ci];
    if (g.dx == 0 && g.dy == 0) continue;
    const double heading = std::atan2(g.dy, g.dx);
    const auto at = std::find(directions.begin(), directions.end(), heading);
    direction_of[ci] = static_cast<std::size_t>(at - directions.begin());
    if (at == directions.end()) directions.push_back(heading);
  }
  std::vector<std::vector<std::vector<double>>> room(directions.size(), std::vector<std::vector<double>>(m));
  detail::parallel_for(0, m, [&](int c) {
    for (std::size_t d = 0; d < directions.size(); ++d)
      for (const Pose<double>& q : samples[c])
        room[d][c].push_back(impl_->shooter.shoot({q.x, q.y}, wrap_angle(directions[d] + q.theta)).distance);
  });
  detail::parallel_for(std::size_t{0}, candidates.size(), [&](std::size_t ci) {
    const Motion<double>& g = candidates[ci];
    const double step = std::hypot(g.dx, g.dy), heading = std::atan2(g.dy, g.dx);
    bool proven_free = false;
    for (const Measurement& x : o.measured) {
      const Motion<double>& t = x.motion;
      novelty[ci] = std::min(novelty[ci], std::abs(wrap_angle(g.dtheta - t.dtheta)) + std::hypot(g.dx - t.dx, g.dy - t.dy));
      const double eps = std::isnan(x.tolerance) ? o.tolerance : x.tolerance;
      const double free = x.no_return() ? x.max_range : x.distance;
      if (step > 0 && t.dx == 0 && t.dy == 0 && std::abs(wrap_angle(t.dtheta - heading)) < 1e-9 &&
          free - eps >= step + o.clearance)
        proven_free = true;
    }
    if (novelty[ci] < 1e-9) return;  // measured already: the same reading again says nothing new
    // Otherwise every component's estimate must keep its clearance. Voxel centres are not asked:
    // they need not fit the readings, and hundreds of them would block every move.
    if (step > 0 && !proven_free)
      for (int c = 0; c < m; ++c)
        if (room[direction_of[ci]][c][0] < step + o.clearance) return;
    allowed[ci] = 1;
  });
  // Each kept candidate's heading table, as one measurement slot; the reading is not used.
  std::vector<Measurement> probes;
  std::vector<std::size_t> probe_of(candidates.size(), 0);
  for (std::size_t ci = 0; ci < candidates.size(); ++ci)
    if (allowed[ci]) {
      probe_of[ci] = probes.size();
      probes.push_back({});
      probes.back().motion = candidates[ci];
      probes.back().distance = 1;
    }
  LocalizeOptions po;
  po.resolution = r.resolution;
  const detail::Problem probe = impl_->problem(probes, po, *gd);
  const std::size_t kept_candidates = probes.size();
  const std::size_t budget = static_cast<std::size_t>(std::max(0, o.enclosure_budget));
  const std::size_t per_component = std::max<std::size_t>(1, budget / std::max<std::size_t>(1, m * kept_candidates));
  // When the budget does not give every component one voxel per candidate, the likeliest get it;
  // the others are predicted from their hypotheses' readings and a voxel's spread.
  std::vector<char> has_acceptance(m, 1);
  if (static_cast<std::size_t>(m) * kept_candidates > budget) {
    std::vector<int> by_weight(m);
    for (int c = 0; c < m; ++c) by_weight[c] = c;
    std::stable_sort(by_weight.begin(), by_weight.end(), [&](int a, int b) { return weight[a] > weight[b]; });
    const std::size_t with = std::max<std::size_t>(1, budget / std::max<std::size_t>(1, kept_candidates));
    for (std::size_t t = with; t < by_weight.size(); ++t) has_acceptance[by_weight[t]] = 0;
  }
  // Acceptance sets of each component's used voxels under each kept candidate, widened by 2ε.
  // Candidates that share a translation share a voxel's sensor positions: the edges are sorted
  // by distance once per voxel and translation, and each heading's scan stops at its nearest
  // certain hit.
  std::map<std::pair<double, double>, std::vector<std::size_t>> by_move;
  for (std::size_t ci = 0; ci < candidates.size(); ++ci)
    if (allowed[ci]) by_move[{candidates[ci].dx, candidates[ci].dy}].push_back(probe_of[ci]);
  struct Accepted {
    std::vector<std::pair<double, double>> intervals;
    std::vector<std::size_t> first;  // where each used voxel's intervals start, and the end
  };
  std::vector<Accepted> accepted(kept_candidates * m);
  detail::parallel_for(0, m, [&](int c) {
    RoundingGuard guard;
    detail::EdgeOrder by_distance;
    std::vector<std::pair<double, double>> acc;
    std::vector<detail::Fan> fans;
    std::vector<char> in_map;
    const std::size_t use = has_acceptance[c] ? std::min(voxels[c].size(), per_component) : 0;
    for (std::size_t t = 0; t < use; ++t) {
      // Spread over the component: the voxel nearest the estimate, then every (size / use)-th.
      const VoxelIndex& x = voxels[c][t == 0 ? 0 : 1 + (t - 1) * (voxels[c].size() - 1) / std::max<std::size_t>(1, use - 1)];
      for (const auto& [move, group] : by_move) {
        fans.resize(group.size());
        in_map.resize(group.size());
        double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
        for (std::size_t t = 0; t < group.size(); ++t) {
          in_map[t] = detail::voxel_fan(probe, group[t], x.i, x.j, x.k, fans[t]);
          if (!in_map[t]) continue;
          x0 = std::min(x0, fans[t].px.inf()), x1 = std::max(x1, fans[t].px.sup());
          y0 = std::min(y0, fans[t].py.inf()), y1 = std::max(y1, fans[t].py.sup());
        }
        const bool sorted = !probe.inner_edges && x0 <= x1;
        if (sorted) detail::edges_by_distance(*probe.edges, Interval(x0, x1), Interval(y0, y1), by_distance);
        for (std::size_t t = 0; t < group.size(); ++t) {
          Accepted& a = accepted[group[t] * m + c];
          a.first.push_back(a.intervals.size());
          acc.clear();
          if (in_map[t]) detail::voxel_acceptance(probe, fans[t], acc, sorted ? &by_distance : nullptr);
          for (auto& v : acc) v = {v.first - 2 * o.tolerance, v.second + 2 * o.tolerance};
          detail::merge_intervals(acc);
          a.intervals.insert(a.intervals.end(), acc.begin(), acc.end());
        }
      }
    }
    for (std::size_t pi = 0; pi < kept_candidates; ++pi) accepted[pi * m + c].first.push_back(accepted[pi * m + c].intervals.size());
  });
  std::vector<std::optional<Suggestion>> scored(candidates.size());
  detail::parallel_for(std::size_t{0}, candidates.size(), [&](std::size_t ci) {
    if (!allowed[ci]) return;
    const Motion<double>& g = candidates[ci];
    Suggestion s;
    s.motion = g;
    s.predicted.resize(m);
    s.novelty = novelty[ci];
    // The localizer keeps a voxel when the next reading (within ε of the truth's) meets the
    // voxel's acceptance set: so component b is left by a truth reading v when v lies in the union
    // of its voxels' acceptance sets widened by 2ε.
    std::vector<std::vector<double>> reading(m);
    std::vector<std::vector<std::pair<double, double>>> cover(m);  // merged, sorted
    const double step = std::hypot(g.dx, g.dy);
    for (int c = 0; c < m; ++c) {
      for (std::size_t t = 0; t < samples[c].size(); ++t) {
        // A voxel centre that the move would carry through a wall is no hypothesis for it.
        if (step > 0 && t > 0 && room[direction_of[ci]][c][t] < step) continue;
        reading[c].push_back(impl_->reading_of(samples[c][t], g));
      }
      cover[c] = accepted[probe_of[ci] * m + c].intervals;
      const double spread_of_voxel = has_acceptance[c] ? 0.0 : 1.0;
      for (const double v : reading[c]) {
        const double e = 2 * o.tolerance + spread_of_voxel * (half_voxel + v * half_cell);
        cover[c].push_back({v - e, v + e});
      }
      detail::merge_intervals(cover[c]);
      s.predicted[c] = {reading[c][0], std::max(0.0, cover[c].front().first), cover[c].back().second};  // no reading is < 0
    }
    // Hypothesis readings, sorted, with their prior weights summed: W(x, y) is the weight of the
    // hypotheses reading in [x, y].
    std::vector<std::pair<double, double>> hyp;
    for (int a = 0; a < m; ++a)
      for (const double v : reading[a]) hyp.push_back({v, weight[a] / static_cast<double>(reading[a].size())});
    std::sort(hyp.begin(), hyp.end());
    std::vector<double> prefix(hyp.size() + 1, 0);
    for (std::size_t t = 0; t < hyp.size(); ++t) prefix[t + 1] = prefix[t] + hyp[t].second;
    auto W = [&](double x, double y) {
      const auto from = std::lower_bound(hyp.begin(), hyp.end(), std::pair<double, double>{x, -INFINITY}) - hyp.begin();
      const auto to = std::upper_bound(hyp.begin(), hyp.end(), std::pair<double, double>{y, INFINITY}) - hyp.begin();
      return to > from ? prefix[to] - prefix[from] : 0.0;
    };
    for (int b = 0; b < m; ++b) {
      for (const auto& [x, y] : cover[b]) s.expected_components += W(x, y);  // disjoint pieces
      double kept = 0;  // Σ over b's sampled voxels of the weight of the readings it keeps
      const Accepted& a = accepted[probe_of[ci] * m + b];
      if (a.first.size() > 1) {
        for (const auto& [x, y] : a.intervals) kept += W(x, y);
        s.expected_mass += size[b] * kept / static_cast<double>(a.first.size() - 1);
      } else {
        for (const auto& [x, y] : cover[b]) kept += W(x, y);
        s.expected_mass += size[b] * kept;
      }
    }
    // Groups: runs of the estimates' readings, in order, each within the spread of the last.
    std::vector<int> by_reading(m);
    for (int c = 0; c < m; ++c) by_reading[c] = c;
    auto key = [&](int c) { return std::isnan(s.predicted[c][0]) ? INFINITY : s.predicted[c][0]; };
    std::sort(by_reading.begin(), by_reading.end(), [&](int a, int b) { return key(a) < key(b); });
    double p = 0;
    for (int t = 0; t < m; ++t) {
      if (t > 0 && !together(s, by_reading[t - 1], by_reading[t])) {
        if (p > 0) s.entropy_bits -= p * std::log2(p);
        p = 0;
        ++s.groups;
      }
      p += weight[by_reading[t]];
    }
    if (p > 0) s.entropy_bits -= p * std::log2(p);
    ++s.groups;
    scored[ci] = std::move(s);
  });
  // Pairs of considered components that every candidate so far leaves together: all pairs for
  // the first candidate, then only the survivors (few, once the candidates disagree).
  std::vector<std::pair<int, int>> unseparated;
  for (auto& opt : scored) {
    if (!opt) continue;
    if (out.ranked.empty()) {
      for (int a = 0; a < m; ++a)
        for (int b = a + 1; b < m; ++b)
          if (together(*opt, a, b)) unseparated.push_back({a, b});
    } else {
      std::erase_if(unseparated, [&](const std::pair<int, int>& p) { return !together(*opt, p.first, p.second); });
    }
    out.ranked.push_back(std::move(*opt));
  }
  auto cost = [](const Motion<double>& g) { return std::abs(wrap_angle(g.dtheta)) + 4 * std::hypot(g.dx, g.dy); };
  std::stable_sort(out.ranked.begin(), out.ranked.end(), [&](const Suggestion& a, const Suggestion& b) {
    // Differences below a hundredth of a component are noise of the sampling.
    const double ca = std::round(100 * a.expected_components), cb = std::round(100 * b.expected_components);
    if (ca != cb) return ca < cb;
    if (a.novelty != b.novelty) return a.novelty > b.novelty;
    if (a.expected_mass != b.expected_mass) return a.expected_mass < b.expected_mass;
    if (a.entropy_bits != b.entropy_bits) return a.entropy_bits > b.entropy_bits;
    return cost(a.motion) < cost(b.motion);
  });
  // Components that no candidate separates stay together: report them rather than chase them.
  // Without a usable candidate there are no pairs, so nothing is claimed.
  std::vector<std::vector<int>> alike(m);
  for (const auto& [a, b] : unseparated) alike[a].push_back(b), alike[b].push_back(a);
  std::vector<char> seen(m, 0);
  for (int a = 0; a < m; ++a) {
    if (seen[a] || alike[a].empty()) continue;
    std::vector<int> set{a}, stack{a};
    seen[a] = 1;
    while (!stack.empty()) {
      const int x = stack.back();
      stack.pop_back();
      for (const int y : alike[x])
        if (!seen[y]) {
          seen[y] = 1;
          set.push_back(y);
          stack.push_back(y);
        }
    }
    std::sort(set.begin(), set.end());
    out.inseparable.push_back(std::move(set));
  }
  // Something can still be split unless every considered component is in one inseparable set.
  if (out.ranked.empty()) out.message = "no candidate motion is new and keeps the sensor inside the map";
  out.separable = m > 1 && !out.ranked.empty() &&
                  !(out.inseparable.size() == 1 && static_cast<int>(out.inseparable[0].size()) == m);
  out.time_ms = ms_since(t0);
  return out;
}

}  // namespace fdml
