<launch>
  <!-- A Freiburg SLAM-benchmark log by name: roslaunch flock_slam freiburg.launch dataset:=intel
       (aces, intel, fr079, mit-csail; read from ../shared/datasets/freiburg beside the package). -->
  <arg name="dataset" default="intel"/>
  <arg name="datasets_dir" default="$(find flock_slam)/../shared/datasets"/>
  <arg name="rate" default="1.0"/>
  <arg name="start" default="0"/>
  <arg name="duration" default="0"/>  <!-- seconds of the log to play; 0 = all -->
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find flock_slam)/rviz/flock_slam.rviz"/>
  <arg name="scan_topic" default="scan"/>
  <arg name="save_prefix_on_shutdown" default=""/>
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>  <!-- or config/filter_freiburg.yaml -->
  <arg name="node_config" default="$(find flock_slam)/config/slam_node.yaml"/>
  <arg name="seed" default="-1"/>
  <arg name="exit_with_bag" default="true"/>
  <include file="$(find flock_slam)/launch/replay.launch">
    <arg name="bag" value="$(arg datasets_dir)/freiburg/$(arg dataset).sort.bag"/>
    <arg name="rate" value="$(arg rate)"/>
    <arg name="start" value="$(arg start)"/>
    <arg name="duration" value="$(arg duration)"/>
    <arg name="rviz" value="$(arg rviz)"/>
    <arg name="rviz_config" value="$(arg rviz_config)"/>
    <arg name="scan_topic" value="$(arg scan_topic)"/>
    <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="node_config" value="$(arg node_config)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="exit_with_bag" value="$(arg exit_with_bag)"/>
  </include>
</launch>
