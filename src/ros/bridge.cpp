#include "ros/bridge.hpp"
#include "ros/grid_message.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/pose.hpp"
#include "fdml/io/map.hpp"
#include "fdml/localize/session.hpp"

namespace fdml::ros_bridge {

struct Localization::Impl {
  Settings settings;
  std::unique_ptr<Localizer> localizer;
  std::unique_ptr<Session> session;
  LocalizeOptions options() const {
    LocalizeOptions o;
    o.resolution = settings.resolution;
    o.tolerance = settings.tolerance;
    o.max_outliers = settings.max_outliers;
    o.time_budget_ms = settings.time_budget_ms;
    return o;
  }
};

OccupancyGrid to_occupancy_grid(const GridMessage& m) {
  if (m.width <= 0 || m.height <= 0 || m.data.size() != static_cast<std::size_t>(m.width) * m.height)
    throw std::runtime_error(m.name + ": the OccupancyGrid's data has " + std::to_string(m.data.size()) +
                             " cells, not width x height = " + std::to_string(m.width) + " x " + std::to_string(m.height));
  if (!(m.resolution > 0) || !std::isfinite(m.resolution))
    throw std::runtime_error(m.name + ": the OccupancyGrid's resolution must be > 0");
  OccupancyGrid g;
  g.width = m.width;
  g.height = m.height;
  g.resolution = m.resolution;
  g.origin_x = m.origin.x;
  g.origin_y = m.origin.y;
  g.origin_yaw = m.origin.theta;
  g.name = m.name;
  g.cells.resize(m.data.size());
  for (int row = 0; row < m.height; ++row)  // ROS row 0 is at the origin; fdml's row 0 is the top
    for (int col = 0; col < m.width; ++col) {
      const int v = m.data[static_cast<std::size_t>(row) * m.width + col];
      Occupancy c = Occupancy::Unknown;
      if (v >= 0 && v >= 100 * m.occupied_thresh) c = Occupancy::Occupied;
      if (v >= 0 && v <= 100 * m.free_thresh) c = Occupancy::Free;
      g.cells[static_cast<std::size_t>(m.height - 1 - row) * m.width + col] = c;
    }
  return g;
}

namespace {

template <class F>
auto translated(F&& f) {
  try {
    return f();
  } catch (const fdml::Error& e) {
    throw std::runtime_error(e.what());
  }
}

}  // namespace

Localization::Localization(const GridMessage& map, const Settings& settings) : impl_(std::make_unique<Impl>()) {
  translated([&] {
    OccupancyOptions o;
    o.unknown = parse_unknown_pixels(settings.unknown);
    o.thin_walls = parse_thin_walls(settings.thin_walls);
    o.clearance = settings.clearance;
    impl_->settings = settings;
    impl_->localizer = std::make_unique<Localizer>(occupancy_to_map(to_occupancy_grid(map), o));
    impl_->session = std::make_unique<Session>(*impl_->localizer);
    return 0;
  });
}

Localization::Localization(const std::string& map_file, const Settings& settings) : impl_(std::make_unique<Impl>()) {
  translated([&] {
    MapOptions o;
    o.unknown = parse_unknown_pixels(settings.unknown);
    o.thin_walls = parse_thin_walls(settings.thin_walls);
    o.clearance = settings.clearance;
    impl_->settings = settings;
    impl_->localizer = std::make_unique<Localizer>(load_map_interval(map_file, o));
    impl_->session = std::make_unique<Session>(*impl_->localizer);
    return 0;
  });
}

Localization::~Localization() = default;
Localization::Localization(Localization&&) noexcept = default;
Localization& Localization::operator=(Localization&&) noexcept = default;

void Localization::start(const Pose2& mounting) {
  translated([&] {
    impl_->session = std::make_unique<Session>(*impl_->localizer, Pose<double>{mounting.x, mounting.y, mounting.theta});
    return 0;
  });
}

void Localization::add_beam(const Pose2& odom, double beam_angle, double range, double range_max) {
  if (std::isnan(range) || !(range > 0)) throw std::runtime_error("a beam's range must be > 0 or +inf, found " + std::to_string(range));
  const bool no_return = std::isinf(range) || (range_max > 0 && range > range_max);
  translated([&] {
    impl_->session->add_beam({odom.x, odom.y, odom.theta}, beam_angle,
                             no_return ? std::numeric_limits<double>::quiet_NaN() : range, impl_->settings.tolerance,
                             range_max > 0 ? range_max : std::numeric_limits<double>::infinity());
    return 0;
  });
}

std::size_t Localization::size() const { return impl_->session->size(); }

std::string Localization::positions() const { return impl_->localizer->map().positions_note(); }

std::string Localization::prepare(const std::string& cache) const {
  const MapIndexInfo mi = impl_->localizer->map_index(cache);
  translated([&] {
    impl_->localizer->prepare(impl_->options());
    return 0;
  });
  return "map index: " + to_string(mi) + (mi.note.empty() ? "" : " (" + mi.note + ")");
}

Answer Localization::localize() const {
  return translated([&] {
    const LocalizeOptions o = impl_->options();
    const auto t0 = std::chrono::steady_clock::now();
    const SessionAnswer s = impl_->session->localize(o);
    Answer a;
    a.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    a.status = to_string(s.result.status);
    for (const BaseHypothesis& h : s.hypotheses)
      a.hypotheses.push_back({{h.pose.x, h.pose.y, h.pose.theta}, h.covariance, h.box, h.loss, h.voxels});
    a.summary = a.status + ": " + std::to_string(a.hypotheses.size()) + " hypothesis(es) from " +
                std::to_string(impl_->session->size()) + " readings, " + std::to_string(s.result.cloud.size()) +
                " voxels at n = " + std::to_string(o.resolution) + ", " + std::to_string(static_cast<long>(a.ms)) + " ms";
    return a;
  });
}

bool usable_range(float range, float range_min) {
  return !std::isnan(range) && range != -INFINITY && (std::isinf(range) || range >= range_min);
}

std::vector<int> usable_beams(const std::vector<float>& ranges, float range_min, std::vector<int> wanted) {
  std::sort(wanted.begin(), wanted.end());
  const int n = static_cast<int>(ranges.size());
  std::vector<int> out;
  int last = -1;
  for (const int i : wanted) {
    if (i < 0 || i >= n) continue;
    int j = std::max(i, last + 1);
    while (j < n && !usable_range(ranges[j], range_min)) ++j;
    if (j >= n) break;
    out.push_back(last = j);
  }
  return out;
}

int usable_beam_ahead(const std::vector<float>& ranges, float range_min, double angle_min, double angle_increment) {
  if (angle_increment == 0) return -1;
  const long j = std::lround(-angle_min / angle_increment);
  const bool ok = j >= 0 && j < static_cast<long>(ranges.size()) && usable_range(ranges[j], range_min);
  return ok ? static_cast<int>(j) : -1;
}

bool turned_by(double from, double to, double step) { return std::abs(wrap_angle(to - from)) >= step; }

double beam_delay(double time_increment, int j) {
  const double dt = std::isfinite(time_increment) && time_increment > 0 ? time_increment : 0.0;
  return std::min(dt * j, 60.0);
}

std::vector<int> pick_beams(int n, int k) {
  std::vector<int> out;
  if (n <= 0 || k <= 0) return out;
  if (k > n) k = n;
  for (int i = 0; i < k; ++i) out.push_back(static_cast<int>(static_cast<long long>(i) * n / k));
  return out;
}

}  // namespace fdml::ros_bridge
