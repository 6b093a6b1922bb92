"""Across hosts (issue 6): the three robots of bags/sim_three.bag in network
namespaces of their own, each with its master, SLAM, handler and DDS link
on its veth address, joined by scripts/flock_netem_switch with 50 ms one-way
delay and 10 % frame loss. Every pair must still merge on both sides,
nothing may be rejected, and the switch must really have dropped and
delayed. Needs root (network namespaces); skipped otherwise. About two
minutes."""
import json
import os
import subprocess

import pytest

from test_masterless import BAG, ROOT, assert_links_clean, assert_pairs_merged


def masters_in_netns(tmp_path_factory, name, *flags):
    """scripts/flock_masters --netns on the three robots of the bag with `flags`: its masters.json (and stdout), or a
    skip where network namespaces cannot be used."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    # Making one is not enough: entering it remounts / (fails in a chroot).
    probe = subprocess.run(["ip", "netns", "add", "flprobe"], capture_output=True, text=True)
    if probe.returncode == 0:
        probe = subprocess.run(["ip", "netns", "exec", "flprobe", "true"], capture_output=True, text=True)
    subprocess.run(["ip", "netns", "del", "flprobe"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip("cannot use a network namespace here: " + probe.stderr.strip())
    out = tmp_path_factory.mktemp(name)
    proc = subprocess.run([os.path.join(ROOT, "scripts", "flock_masters"), "--bag", BAG, "--agents", "3",
                           "--seed", "1", "--netns", "--out", str(out)] + list(flags),
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    summary = json.load(open(os.path.join(out, "masters.json")))
    summary["stdout"] = proc.stdout
    return summary


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return masters_in_netns(tmp_path_factory, "netns", "--delay-ms", "50", "--loss", "0.1")


def test_the_switch_dropped_a_tenth_and_delayed(run):
    sw = run["switch"]
    assert sw["received"] > 10000
    assert 0.08 <= sw["dropped"] / sw["received"] <= 0.12, sw
    assert sw["delay_ms"] == 50.0


def test_every_pair_merges_on_both_sides_through_the_faults(run):
    assert_pairs_merged(run["robots"]["robot1"]["reports"])


def test_links_rejected_nothing(run):
    assert_links_clean(run, require_all_peers=False)


def test_exchanges_take_the_delay_but_finish(run):
    exchanges = [x for x in run["robots"]["robot1"]["reports"] if x["accepted"] and x["exchange_ms"] > 0]
    assert len(exchanges) >= 6
    # Each way at least one crossing of the 50 ms switch; and within the handler's 10 s.
    assert all(100.0 <= x["exchange_ms"] <= 10000.0 for x in exchanges), exchanges
