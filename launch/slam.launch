<launch>
  <!-- flock_slam_node for one robot. Included by robot.launch and replay.launch. -->
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <arg name="node_config" default="$(find flock_slam)/config/slam_node.yaml"/>
  <arg name="scan_topic" default="scan"/>
  <arg name="map_frame" default="map"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="base_frame" default="base_link"/>
  <arg name="seed" default="-1"/>
  <arg name="save_prefix_on_shutdown" default=""/>
  <arg name="output" default="screen"/>

  <node pkg="flock_slam" type="flock_slam_node" name="flock_slam" output="$(arg output)">
    <rosparam file="$(arg node_config)" command="load"/>
    <param name="config_file" value="$(arg config)"/>
    <param name="scan_topic" value="$(arg scan_topic)"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <param name="odom_frame" value="$(arg odom_frame)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
  </node>
</launch>
