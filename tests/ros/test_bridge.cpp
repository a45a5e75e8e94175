// The node's reading of a nav_msgs/OccupancyGrid: the cells that map_server publishes from a YAML
// (0 free, 100 occupied, −1 and 1–99 neither) mean what the YAML reader makes of that YAML, rows
// are flipped (ROS's row 0 is at the origin), and malformed messages are refused.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace fdml::ros_bridge
