<launch>
  <!-- Replaying a bag: rosbag play with clock, use_sim_time, the node, rviz if asked.
       roslaunch flock_slam replay.launch bag:=$(pwd)/bags/sim_single.bag scan_topic:=/robot1/scan \
         base_frame:=robot1/base_link odom_frame:=robot1/odom rviz:=true
       When the bag is over (exit_with_bag, the default), the node is asked to shut down once it has
       accounted for every scan it received (its summary prints, save_prefix_on_shutdown is written), and so is
       rviz, and then the launch ends as Ctrl-C would end it (scripts/flock_play). -->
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
  <arg name="node_config" default="$(find flock_slam)/config/slam_node.yaml"/>
  <arg name="seed" default="-1"/>
  <arg name="save_prefix_on_shutdown" default=""/>
  <arg name="rviz" default="false"/>
  <arg name="exit_with_bag" default="true"/>  <!-- false (tests): everything stays up after the bag ends -->
  <arg name="rviz_config" default="$(find flock_slam)/rviz/flock_slam.rviz"/>

  <param name="/use_sim_time" value="true"/>
  <arg name="end_nodes" value="$(eval ('/flock_slam' + (' /rviz' if str(arg('rviz')).lower() == 'true' else '')) if str(arg('exit_with_bag')).lower() == 'true' else '')"/>
  <arg name="span" value="$(eval ('-u ' + str(arg('duration'))) if float(arg('duration')) > 0 else '')"/>
  <node pkg="flock_slam" type="flock_play" name="player" output="screen"
        args="--end-nodes '$(arg end_nodes)' -- --clock --quiet -d $(arg delay) -r $(arg rate) -s $(arg start) $(arg span) $(arg bag)"/>
  <include file="$(find flock_slam)/launch/slam.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="node_config" value="$(arg node_config)"/>
    <arg name="scan_topic" value="$(arg scan_topic)"/>
    <arg name="base_frame" value="$(arg base_frame)"/>
    <arg name="odom_frame" value="$(arg odom_frame)"/>
    <arg name="map_frame" value="$(arg map_frame)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
  </include>
  <!-- rviz follows the robot (its view tracks base_frame) and shows the replayed scan. -->
  <node if="$(arg rviz)" pkg="flock_slam" type="flock_rviz" name="rviz"
        args="--config $(arg rviz_config) --scan-topic $(arg scan_topic) --base-frame $(arg base_frame) --map-frame $(arg map_frame)"/>
</launch>
