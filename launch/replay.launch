<launch>
  <!-- Replaying a bag: rosbag play with clock, use_sim_time, the node, rviz if asked.
       roslaunch flock_slam replay.launch bag:=$(pwd)/bags/sim_single.bag scan_topic:=/robot1/scan \
         base_frame:=robot1/base_link odom_frame:=robot1/odom rviz:=true -->
  <arg name="bag"/>
  <arg name="rate" default="1.0"/>
  <arg name="start" default="0"/>
  <arg name="duration" default="0"/>  <!-- seconds of the bag to play; 0 = all -->
  <arg name="delay" default="2.0"/>   <!-- lets the node subscribe before the first scan -->
  <arg name="scan_topic" default="scan"/>
  <arg name="base_frame" default="base_link"/>
  <arg name="odom_frame" default="odom"/>
  <arg name="map_frame" default="map"/>
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <arg name="seed" default="-1"/>
  <arg name="save_prefix_on_shutdown" default=""/>
  <arg name="rviz" default="false"/>
  <arg name="exit_with_bag" default="true"/>  <!-- false (tests): everything stays up after the bag ends -->
  <arg name="rviz_config" default="$(find flock_slam)/rviz/flock_slam.rviz"/>

  <param name="/use_sim_time" value="true"/>
  <node if="$(eval float(arg('duration')) > 0)" pkg="rosbag" type="play" name="player" required="$(arg exit_with_bag)" output="screen"
        args="--clock --quiet -d $(arg delay) -r $(arg rate) -s $(arg start) -u $(arg duration) $(arg bag)"/>
  <node unless="$(eval float(arg('duration')) > 0)" pkg="rosbag" type="play" name="player" required="$(arg exit_with_bag)" output="screen"
        args="--clock --quiet -d $(arg delay) -r $(arg rate) -s $(arg start) $(arg bag)"/>
  <include file="$(find flock_slam)/launch/slam.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="scan_topic" value="$(arg scan_topic)"/>
    <arg name="base_frame" value="$(arg base_frame)"/>
    <arg name="odom_frame" value="$(arg odom_frame)"/>
    <arg name="map_frame" value="$(arg map_frame)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
  </include>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(arg rviz_config)"/>
</launch>
