// The node's reading of a nav_msgs/OccupancyGrid: the cells that map_server publishes from a YAML
// (0 free, 100 occupied, −1 and 1–99 neither) mean what the YAML reader makes of that YAML, rows
// are flipped (ROS's row 0 is at the origin), and malformed messages are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "ros/grid_message.hpp"

namespace fdml::ros_bridge {
namespace {

GridMessage message(std::vector<std::int8_t> data, int width) {
  GridMessage m;
  m.width = width;
  m.height = static_cast<int>(data.size()) / width;
  m.resolution = 0.05;
  m.origin = {1, 2, 0};
  m.data = std::move(data);
  return m;
}

TEST(RosBridge, PublishedCellsMeanWhatTheYamlReaderMakesOfThem) {
  const GridMessage m = message({0, 100, -1, 50, 19, 65, 1, 99}, 8);
  const OccupancyGrid g = to_occupancy_grid(m);
  const std::vector<Occupancy> want{Occupancy::Free,    Occupancy::Occupied, Occupancy::Unknown, Occupancy::Unknown,
                                    Occupancy::Unknown, Occupancy::Unknown,  Occupancy::Unknown, Occupancy::Unknown};
  ASSERT_EQ(g.cells.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_EQ(g.cells[i], want[i]) << "value " << int(m.data[i]);
  GridMessage slam = m;  // probabilities, read with map_server's usual thresholds
  slam.free_thresh = 0.196;
  slam.occupied_thresh = 0.65;
  const OccupancyGrid p = to_occupancy_grid(slam);
  EXPECT_EQ(p.cells[4], Occupancy::Free);      // 19
  EXPECT_EQ(p.cells[5], Occupancy::Occupied);  // 65
  EXPECT_EQ(p.cells[3], Occupancy::Unknown);   // 50
  EXPECT_EQ(p.cells[7], Occupancy::Occupied);  // 99
}

TEST(RosBridge, RowsAreFlippedAndTheOriginKept) {
  // ROS row 0 (at the origin, y smallest) is free, row 1 occupied: fdml's row 0 is the top.
  const OccupancyGrid g = to_occupancy_grid(message({0, 0, 100, 100}, 2));
  EXPECT_EQ(g.at(0, 0), Occupancy::Occupied);
  EXPECT_EQ(g.at(1, 1), Occupancy::Free);
  EXPECT_EQ(g.origin_x, 1);
  EXPECT_EQ(g.origin_y, 2);
  EXPECT_EQ(g.resolution, 0.05);
}

TEST(RosBridge, MalformedMessagesAreRefused) {
  GridMessage m = message({0, 0, 0, 0}, 2);
  m.data.pop_back();
  EXPECT_THROW(to_occupancy_grid(m), std::runtime_error);
  m = message({0, 0, 0, 0}, 2);
  m.resolution = 0;
  EXPECT_THROW(to_occupancy_grid(m), std::runtime_error);
  m = message({100, 100, 100, 100}, 2);
  EXPECT_THROW(Localization(m, Settings{}), std::runtime_error);  // no free cell
}

TEST(RosBridge, TheClearanceReachesTheMap) {
  std::vector<std::int8_t> room(20 * 20, 0);
  for (int r = 0; r < 20; ++r)
    for (int c = 0; c < 20; ++c)
      if (r == 0 || c == 0 || r == 19 || c == 19) room[r * 20 + c] = 100;
  Settings s;
  s.clearance = 0.1;
  EXPECT_NE(Localization(message(room, 20), s).positions().find("0.1 m from every obstacle"), std::string::npos);
  EXPECT_EQ(Localization(message(room, 20), Settings{}).positions().find("from every obstacle"), std::string::npos);
  s.clearance = 1;  // more than the room's half width
  EXPECT_THROW(Localization(message(room, 20), s), std::runtime_error);
}

// REP 117's beams, as the node and the bag reader choose them.
TEST(RosBridge, BeamsAreTheNextUsableOnesInOrder) {
  const float inf = INFINITY, nan = NAN;
  const std::vector<float> r{1.0f, nan, -inf, 0.01f, 2.0f, inf, 3.0f, nan};  // range_min 0.05
  EXPECT_TRUE(usable_range(inf, 0.05f));
  EXPECT_FALSE(usable_range(-inf, 0.05f));
  EXPECT_FALSE(usable_range(nan, 0.05f));
  EXPECT_FALSE(usable_range(0.01f, 0.05f));
  // In order: −1 is outside the scan; 1 is not usable and beam 4 stands for it; each 4 then takes
  // the next beam after the one before (5, 6); 7 is not usable and nothing after it is; 9 is outside.
  EXPECT_EQ(usable_beams(r, 0.05f, {4, 1, 9, -1, 4, 7}), (std::vector<int>{4, 5, 6}));
  EXPECT_EQ(usable_beams(r, 0.05f, {0, 6}), (std::vector<int>{0, 6}));
  // The beam ahead of a scan from −π in 8 steps of π/4 is beam 4, usable here; from −3π/4, beam 3.
  EXPECT_EQ(usable_beam_ahead(r, 0.05f, -M_PI, M_PI / 4), 4);
  EXPECT_EQ(usable_beam_ahead(r, 0.05f, -3 * M_PI / 4, M_PI / 4), -1);
  EXPECT_EQ(usable_beam_ahead(r, 0.05f, -M_PI, 0), -1);
  EXPECT_EQ(usable_beam_ahead(r, 0.05f, 0.1, M_PI / 4), 0);   // the beam nearest 0
  EXPECT_EQ(usable_beam_ahead(r, 0.05f, 0.5, 0.1), -1);       // every beam to the left
  EXPECT_TRUE(turned_by(3.0, -3.0, 0.28));   // 0.283 rad the short way, across ±π
  EXPECT_FALSE(turned_by(3.0, -3.0, 0.29));
  EXPECT_TRUE(turned_by(0.0, -0.8, 0.785));
}

TEST(RosBridge, EachBeamIsDelayedByItsShareOfTheSweep) {
  EXPECT_DOUBLE_EQ(beam_delay(0.1 / 360, 0), 0.0);
  EXPECT_DOUBLE_EQ(beam_delay(0.1 / 360, 180), 0.05);
  EXPECT_DOUBLE_EQ(beam_delay(0.0, 359), 0.0);  // a driver that fills in no timing
  EXPECT_DOUBLE_EQ(beam_delay(-1e-4, 10), 0.0);
  EXPECT_DOUBLE_EQ(beam_delay(NAN, 10), 0.0);
  EXPECT_DOUBLE_EQ(beam_delay(INFINITY, 10), 0.0);
  EXPECT_DOUBLE_EQ(beam_delay(1e300, 1000), 60.0);  // bounded: a ros::Duration cannot overflow
}

}  // namespace
}  // namespace fdml::ros_bridge
