<launch>
  <!-- The simulated flock replayed online: a bag with robot1..robotN (N = 2 to
       4), one namespaced agent each, meeting where the simulator's rendezvous
       file says (or when told: rosservice call /robot1/flock_slam/meet robot2,
       or a flock_slam/Rendezvous on /flock/rendezvous).
       roslaunch flock_slam flock_replay.launch                      (sim_three)
       roslaunch flock_slam flock_replay.launch bag:=$(find flock_slam)/bags/sim_two.bag \
         rendezvous_file:=$(find flock_slam)/bags/sim_two.rendezvous.yaml agents:=2 -->
  <arg name="bag" default="$(find flock_slam)/bags/sim_three.bag"/>
  <arg name="rendezvous_file" default="$(find flock_slam)/bags/sim_three.rendezvous.yaml"/>
  <arg name="agents" default="3"/>
  <arg name="rate" default="1.0"/>
  <arg name="duration" default="0"/>  <!-- seconds of the bag to play; 0 = all -->
  <arg name="delay" default="3.0"/>   <!-- lets the agents subscribe before the first scan -->
  <arg name="config" default="$(find flock_slam)/config/slam.yaml"/>
  <arg name="flock_config" default="$(find flock_slam)/config/flock.yaml"/>
  <arg name="flock_node_config" default="$(find flock_slam)/config/flock_node.yaml"/>
  <arg name="seed" default="-1"/>  <!-- robotK gets seed + K - 1, as flock offline does -->
  <arg name="rviz" default="false"/>
  <!-- Meetings by proximity instead of the schedule: each robot's distance to the others from the
       bag's ground truth on /robotK/proximity (scripts/flock_sim_proximity). -->
  <arg name="proximity" default="false"/>
  <arg name="proximity_m" default="4.0"/>  <!-- the simulator's meeting distance -->
  <!-- The same readings as a range beacon's (both modes, unless false): each relative pose search is limited to the
       peer at the measured distance (flock.yaml relative_pose.range_*), as flock offline does with the scenario's
       proximity_rate_hz (the last reading before the peer's scan). With the schedule, a reading starts nothing
       (proximity_max_distance_m 0). -->
  <arg name="ranges" default="true"/>
  <arg name="proximity_rate" default="10"/>
  <arg name="exit_with_bag" default="true"/>  <!-- false (tests): everything stays up after the bag ends -->
  <!-- Place recognition between the agents, no meeting needed (flock.yaml places:; ~flock/place_recognition). -->
  <arg name="place_recognition" default="false"/>

  <param name="/use_sim_time" value="true"/>
  <node if="$(eval float(arg('duration')) > 0)" pkg="rosbag" type="play" name="player" required="$(arg exit_with_bag)" output="screen"
        args="--clock --quiet -d $(arg delay) -r $(arg rate) -u $(arg duration) $(arg bag)"/>
  <node unless="$(eval float(arg('duration')) > 0)" pkg="rosbag" type="play" name="player" required="$(arg exit_with_bag)" output="screen"
        args="--clock --quiet -d $(arg delay) -r $(arg rate) $(arg bag)"/>
  <include file="$(find flock_slam)/launch/flock_agent.launch">
    <arg name="agent" value="robot1"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="flock_config" value="$(arg flock_config)"/>
    <arg name="flock_node_config" value="$(arg flock_node_config)"/>
    <arg name="rendezvous_file" value="$(eval '' if arg('proximity') else arg('rendezvous_file'))"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="place_recognition" value="$(arg place_recognition)"/>
  </include>
  <include file="$(find flock_slam)/launch/flock_agent.launch">
    <arg name="agent" value="robot2"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="flock_config" value="$(arg flock_config)"/>
    <arg name="flock_node_config" value="$(arg flock_node_config)"/>
    <arg name="rendezvous_file" value="$(eval '' if arg('proximity') else arg('rendezvous_file'))"/>
    <arg name="seed" value="$(eval int(arg('seed')) + 1 if int(arg('seed')) >= 0 else -1)"/>
    <arg name="place_recognition" value="$(arg place_recognition)"/>
  </include>
  <include if="$(eval int(arg('agents')) >= 3)" file="$(find flock_slam)/launch/flock_agent.launch">
    <arg name="agent" value="robot3"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="flock_config" value="$(arg flock_config)"/>
    <arg name="flock_node_config" value="$(arg flock_node_config)"/>
    <arg name="rendezvous_file" value="$(eval '' if arg('proximity') else arg('rendezvous_file'))"/>
    <arg name="seed" value="$(eval int(arg('seed')) + 2 if int(arg('seed')) >= 0 else -1)"/>
    <arg name="place_recognition" value="$(arg place_recognition)"/>
  </include>
  <include if="$(eval int(arg('agents')) >= 4)" file="$(find flock_slam)/launch/flock_agent.launch">
    <arg name="agent" value="robot4"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="flock_config" value="$(arg flock_config)"/>
    <arg name="flock_node_config" value="$(arg flock_node_config)"/>
    <arg name="rendezvous_file" value="$(eval '' if arg('proximity') else arg('rendezvous_file'))"/>
    <arg name="seed" value="$(eval int(arg('seed')) + 3 if int(arg('seed')) >= 0 else -1)"/>
    <arg name="place_recognition" value="$(arg place_recognition)"/>
  </include>
  <arg name="near_m" value="$(eval arg('proximity_m') if arg('proximity') else 0.0)"/>
  <param if="$(eval arg('proximity') or arg('ranges'))" name="/robot1/flock_slam/flock/proximity_max_distance_m" value="$(arg near_m)"/>
  <param if="$(eval arg('proximity') or arg('ranges'))" name="/robot2/flock_slam/flock/proximity_max_distance_m" value="$(arg near_m)"/>
  <param if="$(eval arg('proximity') or arg('ranges'))" name="/robot3/flock_slam/flock/proximity_max_distance_m" value="$(arg near_m)"/>
  <param if="$(eval arg('proximity') or arg('ranges'))" name="/robot4/flock_slam/flock/proximity_max_distance_m" value="$(arg near_m)"/>
  <node if="$(eval arg('proximity') or arg('ranges'))" pkg="flock_slam" type="flock_sim_proximity" name="proximity" output="screen">
    <param name="robots" value="$(eval ' '.join('robot%d' % (k + 1) for k in range(int(arg('agents')))))"/>
    <param name="rate" value="$(arg proximity_rate)"/>
  </node>
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(find flock_slam)/rviz/flock.rviz"/>
</launch>
