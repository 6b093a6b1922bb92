"""The masterless flock end to end (issue 6): the three robots of
bags/sim_three.bag, each with its own ROS master, SLAM, handler and
flock_dds_link, DDS on loopback (scripts/flock_masters). robot2 is killed
(-9) the moment its first rendezvous is announced, mid-exchange, and
restarted 5 s later from its autosaved map. Every pair must merge, the two
others must keep mapping through the fault, robot2 must resume from exactly
its last saved map and merge again, nothing may be rejected on the links,
and every map file left behind must be whole. The bag plays at its own
speed, as in test_netns and test_secure_flock (the three robots take about
0.6 of a core here; at half speed this test took 3.5 minutes of the suite's
budget for nothing they do not check): about two minutes."""
import json
import os
import re
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BAG = os.path.join(ROOT, "bags", "sim_three.bag")
SCANS = 847  # per robot in the bag


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    try:
        import rosbag  # noqa: F401
    except ImportError:
        pytest.skip("Debian's python3-rosbag is needed (run with /usr/bin/python3)")
    if not os.environ.get("ROS_PACKAGE_PATH"):
        pytest.skip("the workspace is not sourced (scripts/run_tests.sh does it)")
    out = tmp_path_factory.mktemp("masters")
    proc = subprocess.run([os.path.join(ROOT, "scripts", "flock_masters"), "--bag", BAG, "--agents", "3",
                           "--seed", "1", "--kill", "robot2@exchange", "--restart-after", "5", "--rate", "1",
                           "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.load(open(os.path.join(out, "masters.json")))
    summary["out"] = str(out)
    return summary


def events(run, name):
    return [e for e in run["events"] if e["event"] == name]


def warnings(run, robot):
    """The robot's warnings and errors (skipped or dropped scans say why poses are missing)."""
    log = open(os.path.join(run["out"], robot + ".robot.log"), errors="replace").read().splitlines()
    return [line for line in log if "WARN" in line or "ERROR" in line][-10:]


def assert_pairs_merged(reports):
    for a, b in [("robot1", "robot2"), ("robot1", "robot3"), ("robot2", "robot3")]:
        for agent, peer in [(a, b), (b, a)]:
            assert any(r["agent"] == agent and r["peer"] == peer and r["accepted"] for r in reports), \
                "%s never merged %s: %s" % (agent, peer, [(r["agent"], r["peer"], r["reason"]) for r in reports])


def assert_links_clean(run, require_all_peers=True):
    for robot, info in run["robots"].items():
        stats = info["stats"]
        assert stats is not None, robot
        for key in ["rejected_truncated", "rejected_oversized", "rejected_version", "rejected_corrupted",
                    "rejected_unknown_kind", "send_failures"]:
            assert stats[key] == 0, (robot, key, stats)
        if require_all_peers:
            assert sorted(stats["peers"]) == sorted(set(run["robots"]) - {robot}), (robot, stats)
        assert stats["received"] > 0 and stats["sent"] > 0


def test_every_pair_merges_on_both_sides(run):
    # robot1's master sees every robot's reports: they cross the DDS domain.
    assert_pairs_merged(run["robots"]["robot1"]["reports"])


def test_the_kill_came_mid_exchange_and_the_others_went_on(run):
    killed = events(run, "killed")
    assert len(killed) == 1 and killed[0]["robot"] == "robot2"
    t_kill = killed[0]["bag_time"]
    first = [r for r in run["robots"]["robot3"]["reports"] if {r["agent"], r["peer"]} == {"robot2", "robot3"}]
    assert first, "robot3 reported nothing of its first meeting with robot2"
    # The exchange under way when robot2 died: robot2 never reported it.
    assert not any(r["agent"] == "robot2" and r["stamp"] < t_kill for r in first)
    # robot1 and robot3 processed every scan of the bag through the fault.
    for robot in ["robot1", "robot3"]:
        assert run["robots"][robot]["poses"] >= SCANS - 5, (robot, run["robots"][robot]["poses"], warnings(run, robot))


def test_the_killed_robot_resumes_from_its_last_save_and_rejoins(run):
    after = events(run, "map file after the kill")[0]
    assert after["loads"], after
    saves = run["robots"]["robot2"]["saves"]
    restarted = events(run, "restarted")[0]["bag_time"]
    before = [s for s in saves if s["stamp"] < restarted]
    assert before, "robot2 never saved before it was killed"
    # The file on disk is one whole saved version: the newest before the kill.
    assert after["crc32"] == before[-1]["crc32"], (after, before[-3:])
    log = open(os.path.join(run["out"], "robot2.robot.log")).read()
    resumed = re.findall(r"resumed from \S+ \(map version (\d+)", log)
    assert resumed and int(resumed[-1]) == before[-1]["version"]
    # It rejoined: merges with both others after its restart.
    later = [r for r in run["robots"]["robot2"]["reports"] if r["agent"] == "robot2" and r["accepted"]
             and r["stamp"] > restarted]
    assert {r["peer"] for r in later} == {"robot1", "robot3"}, later


def test_links_rejected_nothing_and_saw_every_peer(run):
    assert_links_clean(run)


def test_map_files_left_behind_are_whole(run):
    for robot, info in run["robots"].items():
        assert info["map_file_at_exit"]["loads"], (robot, info["map_file_at_exit"])
