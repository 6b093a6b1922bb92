<launch>
  <!-- One robot. Alone (agent empty): flock_slam_node on live scans and odometry tf.
         roslaunch flock_slam robot.launch scan_topic:=/scan
       In a flock (agent set): the robot's own master runs its SLAM (with the
       correlation filter when the config says filter: correlation), its
       MultiAgentHandler and its flock_dds_link, which carries the flock's
       topics to the other robots over DDS; the map is saved atomically under
       autosave_prefix and a restart resumes from it.
         ROS_MASTER_URI=http://127.0.0.1:11311 roslaunch -p 11311 flock_slam robot.launch agent:=robot1 participant_index:=0
         ROS_MASTER_URI=http://127.0.0.1:11312 roslaunch -p 11312 flock_slam robot.launch agent:=robot2 participant_index:=1
       (docs/flock_dds.md: N robots on one machine or on N hosts).
       Security (a real flock): the link authenticates, checks permissions and
       encrypts with the robot's flock folder (./flock keys add DIR NAME):
         roslaunch flock_slam robot.launch agent:=robot1 security_dir:=/etc/flock/robot1 ...
       security:=off (loopback tests only) runs unauthenticated, with a warning.
       Every node of this file listens on ros_ip (127.0.0.1: only DDS crosses
       hosts); start the master with ROS_IP=127.0.0.1 too (./flock does). -->
  <arg name="agent" default=""/>
  <arg name="scan_topic" default="scan"/>
  <arg name="base_frame" default="$(eval arg('agent') + '/base_link' if arg('agent') else 'base_link')"/>
  <arg name="odom_frame" default="$(eval arg('agent') + '/odom' if arg('agent') else 'odom')"/>
  <arg name="map_frame" default="$(eval arg('agent') + '/map' if arg('agent') else 'map')"/>
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <arg name="node_config" default="$(find flock_slam)/config/slam_node.yaml"/>  <!-- ~ parameters without an arg -->
  <arg name="save_prefix_on_shutdown" default=""/>  <!-- e.g. /tmp/map: .yaml/.pgm/.tbm on exit -->
  <arg name="flock_config" default="$(find flock_slam)/config/flock.yaml"/>
  <arg name="flock_node_config" default="$(find flock_slam)/config/flock_node.yaml"/>
  <arg name="rendezvous_file" default=""/>
  <arg name="seed" default="-1"/>
  <arg name="use_sim_time" default="false"/>  <!-- true when a bag plays with clock on this master -->
  <!-- Persistence (flock): <prefix>.tbm + .resume.yaml every autosave_period_s and on exit. -->
  <arg name="autosave_prefix" default="$(eval env('HOME') + '/.ros/flock_slam/' + arg('agent') if arg('agent') else '')"/>
  <arg name="autosave_period_s" default="10.0"/>
  <arg name="resume" default="$(eval arg('agent') != '')"/>
  <!-- The DDS link (flock). -->
  <arg name="dds" default="$(eval arg('agent') != '')"/>
  <arg name="dds_config" default="$(find flock_slam)/config/dds_link.yaml"/>
  <arg name="domain_id" default="0"/>
  <arg name="address" default="127.0.0.1"/>
  <arg name="participant_index" default="0"/>
  <arg name="peers" default="[127.0.0.1]"/>
  <arg name="max_message_bytes" default="65500"/>
  <arg name="security" default="on"/>  <!-- on: security_dir required; off: no authentication, no encryption -->
  <arg name="security_dir" default=""/>
  <arg name="ros_ip" default="127.0.0.1"/>  <!-- what the nodes listen on and advertise -->
  <arg name="output" default="screen"/>
  <arg name="place_recognition" default="false"/>  <!-- with agent: place recognition with the flock (flock_agent.launch) -->

  <env name="ROS_IP" value="$(arg ros_ip)"/>
  <env name="ROS_HOSTNAME" value="$(arg ros_ip)"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <include unless="$(eval arg('agent') != '')" file="$(find flock_slam)/launch/slam.launch">
    <arg name="config" value="$(arg config)"/>
    <arg name="scan_topic" value="$(arg scan_topic)"/>
    <arg name="base_frame" value="$(arg base_frame)"/>
    <arg name="odom_frame" value="$(arg odom_frame)"/>
    <arg name="map_frame" value="$(arg map_frame)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="node_config" value="$(arg node_config)"/>
    <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
  </include>
  <group if="$(eval arg('agent') != '')">
    <include file="$(find flock_slam)/launch/flock_agent.launch">
      <arg name="agent" value="$(arg agent)"/>
      <arg name="scan_topic" value="$(arg scan_topic)"/>
      <arg name="base_frame" value="$(arg base_frame)"/>
      <arg name="odom_frame" value="$(arg odom_frame)"/>
      <arg name="map_frame" value="$(arg map_frame)"/>
      <arg name="config" value="$(arg config)"/>
      <arg name="node_config" value="$(arg node_config)"/>
      <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
      <arg name="flock_config" value="$(arg flock_config)"/>
      <arg name="flock_node_config" value="$(arg flock_node_config)"/>
      <arg name="rendezvous_file" value="$(arg rendezvous_file)"/>
      <arg name="seed" value="$(arg seed)"/>
      <arg name="autosave_prefix" value="$(arg autosave_prefix)"/>
      <arg name="autosave_period_s" value="$(arg autosave_period_s)"/>
      <arg name="resume" value="$(arg resume)"/>
      <arg name="place_recognition" value="$(arg place_recognition)"/>
    </include>
    <node if="$(arg dds)" pkg="flock_slam" type="flock_dds_link" name="flock_dds_link" ns="$(arg agent)"
          output="$(arg output)" respawn="false">
      <rosparam file="$(arg dds_config)" command="load"/>
      <param name="agent_id" value="$(arg agent)"/>
      <param name="domain_id" value="$(arg domain_id)"/>
      <param name="address" value="$(arg address)"/>
      <param name="participant_index" value="$(arg participant_index)"/>
      <rosparam param="peers" subst_value="true">$(arg peers)</rosparam>
      <param name="max_message_bytes" value="$(arg max_message_bytes)"/>
      <param name="security" value="$(arg security)"/>
      <param name="security_dir" value="$(arg security_dir)"/>
    </node>
  </group>
</launch>
