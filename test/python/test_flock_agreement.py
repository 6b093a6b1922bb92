"""One protocol (issue 17): `flock offline --scenario bags/sim_three.flock.yaml`
and `flock online --bag bags/sim_three.bag` (three flock_slam_node agents,
the bag at 1x) drive the same flock::Exchange, so they accept the same
meetings, computed by the same agents, at relative poses within 0.01 m and
0.1 degrees, and every agent's poses agree too."""
import json
import math
import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
FLOCK = os.path.join(ROOT, "flock")


def run(args, out):
    result = subprocess.run([FLOCK] + args + ["--out", out, "--seed", "1"], capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]


def angle_diff(a, b):
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


@pytest.fixture(scope="module")
def rundir(tmp_path_factory):
    if not os.path.exists(os.path.join(ROOT, ".ws", "devel", "lib", "flock_slam", "flock_slam_node")):
        pytest.skip("the workspace is not built")
    d = tmp_path_factory.mktemp("agreement")
    run(["offline", "--scenario", os.path.join(ROOT, "bags", "sim_three.flock.yaml")], str(d / "offline"))
    run(["online", "--bag", os.path.join(ROOT, "bags", "sim_three.bag")], str(d / "online"))
    return d


@pytest.fixture(scope="module")
def runs(rundir):
    d = rundir
    offline = json.load(open(d / "offline" / "merge_reports.json"))
    online = json.load(open(d / "online" / "online.json"))["reports"]
    return offline, online


@pytest.fixture(scope="module")
def map_tfs(rundir):
    d = rundir
    return (json.load(open(d / "offline" / "summary.json"))["agents"],
            json.load(open(d / "online" / "online.json"))["map_tfs"])


def test_online_and_offline_accept_the_same_meetings_computed_by_the_same_agents(runs):
    offline, online = runs
    # Online, the computing agent's report says "merged"; the other's says
    # whose relative pose it merged.
    on = [(r["peer"], r["agent"]) for r in online if r["accepted"] and r["reason"] == "merged"]
    off = [(r["agent_a"], r["computed_by"]) for r in offline if r["accepted"]]
    assert len(off) == 4, offline  # every meeting of the simulator's file
    assert on == off
    # Every accepted meeting was merged by both sides, online and offline.
    assert sum(1 for r in online if r["accepted"] and r["reason"].startswith("merged (relative pose by")) == 4
    assert all(r.get("merged_by_" + r["agent_a"]) for r in offline if r["accepted"])
    # Nothing was rejected on either side.
    assert not [r for r in online if not r["accepted"]]
    assert not [r for r in offline if not r["accepted"]]


def test_online_and_offline_relative_poses_agree(runs):
    offline, online = runs
    on = [r for r in online if r["accepted"] and r["reason"] == "merged"]
    off = [r for r in offline if r["accepted"]]
    for a, b in zip(on, off):
        (x1, y1, t1), (x2, y2, t2) = a["relative_pose"], b["relative_pose"]
        assert math.hypot(x1 - x2, y1 - y2) <= 0.01, (a, b)
        assert math.degrees(angle_diff(t1, t2)) <= 0.1, (a, b)


def read_tum(path):
    poses = {}
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        v = [float(x) for x in line.split()]
        poses[round(v[0], 3)] = (v[1], v[2], 2.0 * math.atan2(v[6], v[7]))
    return poses


def test_every_agent_maps_the_same_online_and_offline(rundir):
    # The meeting is atomic for each agent's map online too (it holds its
    # scans after the rendezvous' stamp while the exchange runs): every
    # published pose is the offline one.
    for robot in ("robot1", "robot2", "robot3"):
        online = read_tum(rundir / "online" / (robot + ".tum"))
        offline = read_tum(rundir / "offline" / robot / "trajectory.tum")
        assert len(online) == len(offline) == 847, robot
        worst = max(math.hypot(online[t][0] - offline[t][0], online[t][1] - offline[t][1]) for t in offline)
        assert worst <= 0.01, (robot, worst)


def compose_inverse(pose):
    x, y, t = pose
    c, s = math.cos(t), math.sin(t)
    return (-(c * x + s * y), s * x - c * y, -t)


def test_the_tf_between_map_frames_follows_the_refined_relation(map_tfs):
    # The computing agent (the greater name) publishes its map in the smaller
    # name's at the merge, then again as its layer's relation is refined
    # from its own scans (merge.refine_every_scans): online, the last tf is
    # the relation offline's agent ends with, not the meeting's.
    agents, tfs = map_tfs
    layers = {a["name"]: a["layers"] for a in agents}
    assert {(t["parent"], t["child"]) for t in tfs} == {("robot1/map", "robot2/map"), ("robot1/map", "robot3/map"),
                                                        ("robot2/map", "robot3/map")}
    followed = resent = 0
    for t in tfs:
        parent, child = t["parent"].split("/")[0], t["child"].split("/")[0]
        layer = layers[child][parent]  # the computing agent's layer of the other
        refined, meeting = compose_inverse(layer["relation"]), compose_inverse(layer["merged_relation"])
        x, y, yaw = t["transform"]
        off_refined = math.hypot(x - refined[0], y - refined[1])
        off_meeting = math.hypot(x - meeting[0], y - meeting[1])
        print("%s -> %s: %d values sent, the last %.4f m from offline's refined relation, %.4f m from the meeting's"
              % (t["parent"], t["child"], t["values"], off_refined, off_meeting))
        # Online and offline poses agree within 0.01 m; their refinements a little less.
        assert off_refined <= 0.006, t
        assert math.degrees(angle_diff(yaw, refined[2])) <= 0.05, t
        moved = math.hypot(refined[0] - meeting[0], refined[1] - meeting[1])  # offline's refinement
        if moved > 0.002:  # refined at all: the tf was sent again after the merge
            resent += 1
            assert t["values"] >= 2, t
        if moved > 0.008:  # beyond online/offline's own disagreement (up to ~3 mm): it followed
            followed += 1
            assert off_refined < 0.5 * off_meeting, t
    # With the young-map prior (issue 18) the meetings start within a few mm
    # of where refinement takes them (3 mm for robot2 -> robot3), below what
    # tells following from not: then that the tf is re-sent is what is left.
    assert resent >= 1
    print("relations refined beyond 8 mm (the tf followed): %d" % followed)
