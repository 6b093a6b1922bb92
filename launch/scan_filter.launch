<launch>
  <!-- The correlation filter in front of any SLAM:
       roslaunch flock_slam scan_filter.launch scan_in:=/scan scan_out:=/scan_filtered -->
  <arg name="scan_in" default="scan"/>
  <arg name="scan_out" default="scan_filtered"/>
  <arg name="config" default="$(find flock_slam)/config/filter_fast.yaml"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="base_frame" default="base_link"/>
  <node pkg="flock_slam" type="scan_filter_node" name="scan_filter" output="screen">
    <remap from="scan_in" to="$(arg scan_in)"/>
    <remap from="scan_out" to="$(arg scan_out)"/>
    <param name="config_file" value="$(arg config)"/>
    <param name="odom_frame" value="$(arg odom_frame)"/>
    <param name="base_frame" value="$(arg base_frame)"/>
  </node>
</launch>
