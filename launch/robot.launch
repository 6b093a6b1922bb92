<launch>
  <!-- On a robot: live scans and odometry tf, wall-clock time.
       roslaunch flock_slam robot.launch scan_topic:=/scan -->
  <arg name="scan_topic" default="scan"/>
  <arg name="base_frame" default="base_link"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="map_frame" default="map"/>
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <param name="/use_sim_time" value="false"/>
  <include file="$(find flock_slam)/launch/slam.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="scan_topic" value="$(arg scan_topic)"/>
    <arg name="base_frame" value="$(arg base_frame)"/>
    <arg name="odom_frame" value="$(arg odom_frame)"/>
    <arg name="map_frame" value="$(arg map_frame)"/>
  </include>
</launch>
