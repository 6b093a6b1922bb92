"""The launch files: every one is well-formed XML (a '--' in a comment is
enough to break roslaunch), and the flock's resolve to the parameters the
nodes read: one namespaced agent per robot, each with its ~agent_id, its
frames, the schedule and the seed flock offline would give it; a plain
slam.launch starts no flock handler."""
import glob
import os
import xml.etree.ElementTree as ET

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FILES = sorted(glob.glob(os.path.join(ROOT, "launch", "*.launch")) + glob.glob(os.path.join(ROOT, "test", "ros", "*.test")))


@pytest.mark.parametrize("path", FILES, ids=os.path.basename)
def test_well_formed(path):
    assert ET.parse(path).getroot().tag == "launch"


def load(name, argv):
    roslaunch_config = pytest.importorskip("roslaunch.config")
    xmlloader = pytest.importorskip("roslaunch.xmlloader")
    import rospkg
    try:
        rospkg.RosPack().get_path("flock_slam")
    except rospkg.ResourceNotFound:
        pytest.skip("flock_slam is not on ROS_PACKAGE_PATH (source the workspace's devel/setup.bash)")
    config = roslaunch_config.ROSLaunchConfig()
    xmlloader.XmlLoader().load(os.path.join(ROOT, "launch", name), config, argv=argv, verbose=False)
    return {k: p.value for k, p in config.params.items()}, config.nodes


def test_flock_replay_starts_one_agent_per_robot():
    params, nodes = load("flock_replay.launch", ["seed:=5"])
    agents = sorted(n.namespace for n in nodes if n.type == "flock_slam_node")
    assert agents == ["/robot1/", "/robot2/", "/robot3/"]
    for k, robot in enumerate(["robot1", "robot2", "robot3"]):
        p = "/%s/flock_slam/" % robot
        assert params[p + "agent_id"] == robot
        assert params[p + "map_frame"] == robot + "/map"
        assert params[p + "base_frame"] == robot + "/base_link"
        assert params[p + "seed"] == 5 + k  # as flock offline --scenario seeds agent k
        assert params[p + "flock/rendezvous_file"].endswith("bags/sim_three.rendezvous.yaml")
        assert p + "flock/exchange_timeout_s" not in params  # the protocol's timings: config/flock.yaml
        assert params[p + "flock_config"].endswith("config/flock.yaml")
    assert params["/use_sim_time"] is True
    two, nodes = load("flock_replay.launch", ["agents:=2", "seed:=-1"])
    assert sorted(n.namespace for n in nodes if n.type == "flock_slam_node") == ["/robot1/", "/robot2/"]
    assert two["/robot2/flock_slam/seed"] == -1
    # Meetings by proximity: the schedule is off, the proximity source on.
    near, nodes = load("flock_replay.launch", ["proximity:=true"])
    assert all(near["/%s/flock_slam/flock/rendezvous_file" % r] == "" for r in ["robot1", "robot2", "robot3"])
    assert any(n.type == "flock_sim_proximity" for n in nodes)
    assert near["/robot2/flock_slam/flock/proximity_max_distance_m"] == 4.0
    # With the schedule, the same readings are ranges only: they start nothing (0 m), at 10 Hz.
    sched, nodes = load("flock_replay.launch", [])
    prox = [n for n in nodes if n.type == "flock_sim_proximity"]
    assert len(prox) == 1 and sched["/proximity/rate"] == 10
    assert sched["/robot1/flock_slam/flock/proximity_max_distance_m"] == 0.0
    assert sched["/robot1/flock_slam/flock/rendezvous_file"].endswith("sim_three.rendezvous.yaml")
    bare, nodes = load("flock_replay.launch", ["ranges:=false"])
    assert not any(n.type == "flock_sim_proximity" for n in nodes)
    assert "/robot1/flock_slam/flock/proximity_max_distance_m" not in bare


def test_single_robot_launch_has_no_flock():
    params, _ = load("robot.launch", [])
    assert params["/flock_slam/agent_id"] == ""
    assert not any("/flock/" in k for k in params)


def test_flock_robot_launch_brings_up_slam_handler_link_and_persistence():
    params, nodes = load("robot.launch", ["agent:=robot2", "participant_index:=1",
                                          "peers:=[10.0.0.1, 10.0.0.2]", "address:=10.0.0.2"])
    types = sorted((n.namespace, n.type) for n in nodes)
    assert types == [("/robot2/", "flock_dds_link"), ("/robot2/", "flock_slam_node")]
    assert params["/robot2/flock_slam/agent_id"] == "robot2"
    assert params["/robot2/flock_slam/map_frame"] == "robot2/map"
    assert params["/robot2/flock_slam/autosave_prefix"].endswith("/.ros/flock_slam/robot2")
    assert params["/robot2/flock_slam/resume"] is True
    assert params["/robot2/flock_dds_link/agent_id"] == "robot2"
    assert params["/robot2/flock_dds_link/participant_index"] == 1
    assert params["/robot2/flock_dds_link/peers"] == ["10.0.0.1", "10.0.0.2"]
    assert params["/robot2/flock_dds_link/address"] == "10.0.0.2"
    assert params["/robot2/flock_dds_link/max_payload_mb"] > 0  # config/dds_link.yaml loaded
    # Secure by default: the link refuses to start without the robot's flock folder (or security:=off).
    assert params["/robot2/flock_dds_link/security"] == "on"
    assert params["/robot2/flock_dds_link/security_dir"] == ""
    # Only DDS crosses hosts: every node listens on and advertises loopback.
    for node in nodes:
        env = dict(node.env_args)
        assert env.get("ROS_IP") == "127.0.0.1" and env.get("ROS_HOSTNAME") == "127.0.0.1", (node.type, env)


def test_robot_launch_passes_the_flock_folder_and_security_off():
    params, _ = load("robot.launch", ["agent:=robot1", "security_dir:=/etc/flock/robot1"])
    assert params["/robot1/flock_dds_link/security_dir"] == "/etc/flock/robot1"
    params, _ = load("robot.launch", ["agent:=robot1", "security:=off"])
    assert params["/robot1/flock_dds_link/security"] == "off"


def test_mit_stata_launch_fits_the_sequences_layout():
    params, nodes = load("mit_stata.launch", ["bag:=/data/2011-01-19-07-49-38.bag"])
    assert params["/flock_slam/scan_topic"] == "/base_scan"
    assert params["/flock_slam/base_frame"] == "base_footprint"
    assert params["/flock_slam/odom_frame"] == "odom_combined"
    assert params["/flock_slam/config_file"].endswith("config/mit_stata.yaml")
    assert params["/use_sim_time"] is True
    player = [n for n in nodes if n.type == "flock_play"]
    assert len(player) == 1 and "--clock" in player[0].args and "2011-01-19-07-49-38.bag" in player[0].args


def test_freiburg_replay_ends_cleanly_and_rviz_follows_the_robot():
    params, nodes = load("freiburg.launch", ["dataset:=mit-csail", "rviz:=true", "scan_topic:=/scan",
                                             "rviz_config:=/tmp/mine.rviz", "duration:=30"])
    assert params["/flock_slam/scan_topic"] == "/scan"
    player = [n for n in nodes if n.name == "player"]
    assert len(player) == 1 and player[0].type == "flock_play"
    assert not player[0].required  # no red "REQUIRED process has died" at the end of the bag
    args = player[0].args
    assert "--end-nodes '/flock_slam /rviz'" in args and "-u 30" in args and "mit-csail.sort.bag" in args
    rviz = [n for n in nodes if n.name == "rviz"]
    assert len(rviz) == 1 and rviz[0].type == "flock_rviz"
    assert "--config /tmp/mine.rviz" in rviz[0].args and "--scan-topic /scan" in rviz[0].args
    assert "--base-frame base_link" in rviz[0].args
    _, kept = load("freiburg.launch", ["exit_with_bag:=false"])
    assert "--end-nodes ''" in [n for n in kept if n.name == "player"][0].args
    assert "-u " not in [n for n in kept if n.name == "player"][0].args


def test_flock_rviz_fits_the_config_to_the_replay():
    import sys
    import yaml
    sys.path.insert(0, os.path.join(ROOT, "src"))
    from flock_slam_tools import rviz_config as module
    with open(os.path.join(ROOT, "rviz", "flock_slam.rviz")) as f:
        config = module.fit(yaml.safe_load(f), "/robot1/scan", "robot1/base_link", "map")
    manager = config["Visualization Manager"]
    assert [d["Topic"] for d in manager["Displays"] if d["Class"] == "rviz/LaserScan"] == ["/robot1/scan"]
    assert manager["Views"]["Current"]["Target Frame"] == "robot1/base_link"
    assert manager["Global Options"]["Fixed Frame"] == "map"
    assert manager["Global Options"]["Frame Rate"] <= 10  # rviz at 30 fps burns a core
