"""A flock no stranger can join (issue 20), across "hosts": the three robots
of bags/sim_three.bag in network namespaces of their own behind
scripts/flock_netem_switch (20 ms one-way, 2 % of frames dropped, 1 % of the
flock's RTPS messages with a bit flipped and their UDP checksum zeroed; not
discovery or the handshake, whose loss is a denial of service), every link with
DDS Security on from a flock made by scripts/flock_keys, and four others on
the network (./flock masters --intruder): a participant with no
certificate, one with a certificate of another flock's CA, one with the
folder of a robot revoked before the start, and an enrolled robot (robot9)
that sends under robot1's name. Every pair must merge on both sides; the
strangers must receive nothing and get nothing published on any robot's
master; the forged envelopes must be refused by every link (and counted);
the tampered datagrams must never reach a link (no checksum rejection:
DDS Security drops them and reliability resends). Needs root; about two
and a half minutes."""
import subprocess

import pytest

from test_masterless import assert_pairs_merged
from test_netns import masters_in_netns


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    if subprocess.run(["which", "openssl"], capture_output=True).returncode != 0:
        pytest.skip("the openssl command is missing (make deps installs it)")
    return masters_in_netns(tmp_path_factory, "secure", "--delay-ms", "20", "--loss", "0.02", "--tamper", "0.01",
                            "--secure", "--intruder")


def test_every_link_was_secure_and_every_pair_merged(run):
    assert run["secure"]
    for robot, info in run["robots"].items():
        assert info["stats"]["secure"], robot
    assert_pairs_merged(run["robots"]["robot1"]["reports"])


def test_strangers_receive_nothing_and_reach_no_robot(run):
    x = run["intruder"]
    assert set(x["by_stranger"]) == {"intruder", "intruder_ca", "robot8"}
    for name, report in x["by_stranger"].items():
        assert "error" not in report, (name, report)
        assert report["sent"] > 100, (name, report)  # it really tried, for the whole run
        assert report["received"] == 0 and report["received_map_bytes"] == 0, (name, report)
    assert x["accepted_by_robots"] == 0, x
    # Authentication refused them: every robot saw failed handshakes.
    for robot, info in run["robots"].items():
        assert info["stats"]["unauthenticated_participants"] > 0, (robot, info["stats"])
        assert not set(info["presence_from"]) & {"intruder", "intruder_ca", "robot8"}, info["presence_from"]


def test_an_enrolled_robot_sending_as_another_is_refused_by_every_link(run):
    f = run["forger"]
    assert f["sent"] > 100
    assert f["received"] > 0  # enrolled: it reads the flock, as a member may
    assert f["accepted_by_robots"] == 0, f
    for robot, n in f["rejected_sender"].items():
        # Its forgeries (under robot1's name, or speaking for robot1 under its own) and nothing else.
        assert 0 < n <= f["forged"], (robot, f)


def test_tampered_datagrams_never_reach_a_link(run):
    sw = run["switch"]
    assert sw["tampered"] > 100, sw
    for robot, info in run["robots"].items():
        stats = info["stats"]
        for key in ["rejected_truncated", "rejected_oversized", "rejected_version", "rejected_corrupted",
                    "rejected_unknown_kind", "send_failures"]:
            assert stats[key] == 0, (robot, key, stats)
        assert stats["received"] > 0 and stats["sent"] > 0
