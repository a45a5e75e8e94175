# lab_lidar.poly as a ROS map_server occupancy grid, with unknown pixels along the walls
image: lab_occupancy.pgm
resolution: 0.05
origin: [-2.711061, -1.783406, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
