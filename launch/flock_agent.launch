<launch>
  <!-- One agent of a flock in its own namespace: flock_slam_node with its
       MultiAgentHandler. Topics: /<agent>/map (merged after a rendezvous),
       /<agent>/flock_slam/{pose,path,meet}, /<agent>/proximity in; the flock's
       /flock/{rendezvous,exchange,merge_reports}; tf <agent>/map -> <agent>/odom,
       and between two agents' map frames after they merge.
       roslaunch flock_slam flock_agent.launch agent:=robot1 -->
  <arg name="agent"/>
  <arg name="scan_topic" default="scan"/>  <!-- relative: /<agent>/scan -->
  <arg name="base_frame" default="$(arg agent)/base_link"/>
  <arg name="odom_frame" default="$(arg agent)/odom"/>
  <arg name="map_frame" default="$(arg agent)/map"/>
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <arg name="node_config" default="$(find flock_slam)/config/slam_node.yaml"/>
  <arg name="flock_config" default="$(find flock_slam)/config/flock.yaml"/>
  <arg name="flock_node_config" default="$(find flock_slam)/config/flock_node.yaml"/>
  <arg name="rendezvous_file" default=""/>
  <arg name="seed" default="-1"/>
  <arg name="save_prefix_on_shutdown" default=""/>
  <arg name="autosave_prefix" default=""/>
  <arg name="autosave_period_s" default="10.0"/>
  <arg name="resume" default="false"/>
  <!-- true: place recognition with the other agents, no meeting needed (~flock/place_recognition);
       false: as the flock config's places.enabled says -->
  <arg name="place_recognition" default="false"/>
  <group ns="$(arg agent)">
    <param if="$(arg place_recognition)" name="flock_slam/flock/place_recognition" value="true"/>
    <include file="$(find flock_slam)/launch/slam.launch">
      <arg name="config" value="$(arg config)"/>
      <arg name="node_config" value="$(arg node_config)"/>
      <arg name="scan_topic" value="$(arg scan_topic)"/>
      <arg name="base_frame" value="$(arg base_frame)"/>
      <arg name="odom_frame" value="$(arg odom_frame)"/>
      <arg name="map_frame" value="$(arg map_frame)"/>
      <arg name="seed" value="$(arg seed)"/>
      <arg name="save_prefix_on_shutdown" value="$(arg save_prefix_on_shutdown)"/>
      <arg name="agent_id" value="$(arg agent)"/>
      <arg name="flock_config" value="$(arg flock_config)"/>
      <arg name="flock_node_config" value="$(arg flock_node_config)"/>
      <arg name="rendezvous_file" value="$(arg rendezvous_file)"/>
      <arg name="autosave_prefix" value="$(arg autosave_prefix)"/>
      <arg name="autosave_period_s" value="$(arg autosave_period_s)"/>
      <arg name="resume" value="$(arg resume)"/>
    </include>
  </group>
</launch>
