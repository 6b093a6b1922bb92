"""Place recognition online (issue 19): `flock online --bag bags/sim_places.bag
--places` (two flock_slam_node agents, the bag at 2x, no meeting: the robots
drive one loop half a loop apart) and `flock offline --scenario
bags/sim_places.flock.yaml` run the same flock::PlaceRecognizer, so they
verify the same pairs of places in the same order, merge at relations within
0.01 m and 0.1 degrees of each other, near the truth, and map the same."""
import json
import math
import os
import subprocess

import pytest

from test_flock_agreement import FLOCK, ROOT, angle_diff, run

BAGS = os.path.join(ROOT, "bags")


def compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def read_tum(path):
    poses = []
    for line in open(path):
        if line.startswith("#") or not line.strip():
            continue
        v = [float(x) for x in line.split()]
        poses.append((v[0], (v[1], v[2], 2.0 * math.atan2(v[6], v[7]))))
    return poses


@pytest.fixture(scope="module")
def rundir(tmp_path_factory):
    if not os.path.exists(os.path.join(ROOT, ".ws", "devel", "lib", "flock_slam", "flock_slam_node")):
        pytest.skip("the workspace is not built")
    d = tmp_path_factory.mktemp("places")
    # At twice the bag's rate (the nodes use a seventh of a core at 1x), and
    # the offline run meanwhile.
    offline = subprocess.Popen([FLOCK, "offline", "--scenario", os.path.join(BAGS, "sim_places.flock.yaml"), "--out",
                                str(d / "offline"), "--seed", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True)
    run(["online", "--bag", os.path.join(BAGS, "sim_places.bag"), "--agents", "2", "--places", "--rate", "2"],
        str(d / "online"))
    _, err = offline.communicate(timeout=600)
    assert offline.returncode == 0, err[-3000:]
    return d


@pytest.fixture(scope="module")
def runs(rundir):
    offline = json.load(open(rundir / "offline" / "merge_reports.json"))
    online = json.load(open(rundir / "online" / "online.json"))
    return offline, online


def test_the_bag_has_no_meeting():
    assert "[]" in open(os.path.join(BAGS, "sim_places.rendezvous.yaml")).read()


def test_online_and_offline_verify_the_same_places_and_merge_once(runs):
    offline, online = runs
    # Online, the computing agent reports each verification ("place a#i ->
    # b#j ..."); the other agent's report of the merge starts "place: merged".
    on = [r for r in online["reports"] if not r["reason"].startswith("place: ")]
    assert [r["agent"] for r in on] == [r["computed_by"] for r in offline]
    for a, b in zip(on, offline):
        p = b["place"]
        assert a["reason"].startswith("place %s#%d -> %s#%d " % (b["agent_a"], p["peer_place"], b["agent_b"],
                                                                 p["own_place"])), (a, b)
        assert a["accepted"] == b["accepted"], (a, b)
    assert sum(r["accepted"] for r in offline) == 1
    assert [r for r in offline if r.get("verdict") == "to be confirmed"], "a first verification waits for a second"
    # The other agent merged the same evidence the other way round.
    back = [r for r in online["reports"] if r["reason"].startswith("place: merged (relative pose by")]
    assert len(back) == 1 and back[0]["accepted"]


def test_online_and_offline_relations_agree_and_are_true(runs):
    offline, online = runs
    on = [r for r in online["reports"] if r["accepted"] and not r["reason"].startswith("place: ")]
    off = [r for r in offline if r["accepted"]]
    assert len(on) == len(off) == 1
    (x1, y1, t1), (x2, y2, t2) = on[0]["relative_pose"], off[0]["relative_pose"]
    assert math.hypot(x1 - x2, y1 - y2) <= 0.01, (on, off)
    assert math.degrees(angle_diff(t1, t2)) <= 0.1
    # Against the truth (flock online: each map frame is its robot's true pose at its first scan).
    assert on[0]["error_m"] <= 0.1, on[0]
    assert on[0]["error_deg"] <= 1.0, on[0]
    # The tf between the two map frames, from the smaller name's.
    tfs = {(t["parent"], t["child"]) for t in online["map_tfs"]}
    assert tfs == {("robot1/map", "robot2/map")}


def test_every_agent_maps_the_same_online_and_offline(rundir):
    for robot in ("robot1", "robot2"):
        online = dict(read_tum(rundir / "online" / (robot + ".tum")))
        offline = read_tum(rundir / "offline" / robot / "trajectory.tum")
        assert len(offline) > 500
        worst = max(math.hypot(online[t][0] - p[0], online[t][1] - p[1]) for t, p in offline)
        assert worst <= 0.01, (robot, worst)


def true_pose(robot, stamp):
    return min(read_tum(os.path.join(BAGS, "sim_places.%s.gt.tum" % robot)), key=lambda p: abs(p[0] - stamp))[1]


def test_offline_relation_puts_the_peer_where_the_truth_does(rundir, runs):
    offline, _ = runs
    # Each map frame is its robot's base at its first scan.
    truth = {r: true_pose(r, read_tum(rundir / "offline" / r / "trajectory.tum")[0][0]) for r in ("robot1", "robot2")}
    r = [x for x in offline if x["accepted"]][0]
    relation = compose(inverse(truth[r["agent_b"]]), truth[r["agent_a"]])  # the peer's map frame in the computing's
    place = tuple(r["place"]["peer_place_pose"])
    expected, found = compose(relation, place), compose(tuple(r["relative_pose"]), place)
    assert math.hypot(expected[0] - found[0], expected[1] - found[1]) <= 0.1
    assert math.degrees(angle_diff(expected[2], found[2])) <= 1.0


def test_the_reports_count_the_places_traffic_as_offline_does(rundir, runs):
    _, online = runs
    agents = json.load(open(rundir / "offline" / "summary.json"))["agents"]
    offline = {a["name"]: a["places"] for a in agents}
    last = {}
    for r in online["reports"]:
        last[r["agent"]] = r["places"]  # the counts so far, at each report
    assert set(last) == {"robot1", "robot2"}
    for robot, c in last.items():
        off = offline[robot]
        assert c["places_described"] >= 5, (robot, c)
        assert c["places_heard"] >= 5, (robot, c)
        assert c["place_comparisons"] > 0, (robot, c)
        # Descriptors go out until the two have merged, online and offline.
        assert abs(c["place_bytes_sent"] - off["descriptor_bytes_sent"]) <= 0.1 * off["descriptor_bytes_sent"], (
            robot, c, off)
    computing = [r for r in online["reports"] if r["accepted"] and not r["reason"].startswith("place: ")][0]
    assert computing["places"]["place_verifications"] >= 1
    assert computing["places"]["place_request_bytes"] >= computing["bytes_received"] > 0

