<?xml version="1.0"?>
<!-- Installed as share/fdml/package.xml so that rospack and roslaunch find fdml_node
     (installed as lib/fdml/fdml_node, the layout of Debian's ROS packages). -->
<package format="2">
  <name>fdml</name>
  <version>0.1.0</version>
  <description>Certified global localization from a few distance readings: every pose consistent with them.</description>
  <maintainer email="fdml@example.org">fdml developers</maintainer>
  <license>MIT</license>
  <depend>roscpp</depend>
  <depend>tf2_ros</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>std_srvs</depend>
  <depend>std_msgs</depend>
</package>
