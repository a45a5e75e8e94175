<!-- fdml_node beside AMCL: certified global localization on the map AMCL uses.
     roslaunch fdml.launch               (then: rosservice call /fdml_node/global_localization)
     The node reads /map (latched, from map_server), /scan and tf (odom -> base_link -> laser). -->
<launch>
  <arg name="mode" default="scan"/>          <!-- scan: beams of one scan; turn: one beam per turn_step while the robot turns -->
  <arg name="beams" default="6"/>
  <arg name="turn_step" default="0.785398"/> <!-- rad between readings in turn mode -->
  <arg name="resolution" default="256"/>
  <arg name="tolerance" default="0.02"/>     <!-- metres, each reading -->
  <arg name="unknown" default="may-be-free"/> <!-- or obstacle: AMCL's reading of unknown cells -->
  <arg name="thin_walls" default="may-have-gaps"/> <!-- or solid: a straight run of occupied cells is one wall -->
  <arg name="clearance" default="0"/>        <!-- metres the laser keeps from every obstacle: robot radius less its offset -->
  <arg name="map_index_cache" default=""/>   <!-- a file for the map's index: read at start-up, or built and saved there -->
  <arg name="base_frame" default="base_link"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="scan" default="scan"/>
  <arg name="node_exe" default="fdml_node"/>
  <node pkg="fdml" type="$(arg node_exe)" name="fdml_node" output="screen">
    <param name="mode" value="$(arg mode)"/>
    <param name="beams" value="$(arg beams)"/>
    <param name="turn_step" value="$(arg turn_step)"/>
    <param name="resolution" value="$(arg resolution)"/>
    <param name="tolerance" value="$(arg tolerance)"/>
    <param name="unknown" value="$(arg unknown)"/>
    <param name="thin_walls" value="$(arg thin_walls)"/>
    <param name="clearance" value="$(arg clearance)"/>
    <param name="map_index_cache" value="$(arg map_index_cache)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="odom_frame" value="$(arg odom_frame)"/>
    <remap from="scan" to="$(arg scan)"/>
  </node>
</launch>
