"""flock_slam_tools (src/flock_slam_tools): the map-versus-world agreement
behind the flock_sim figure of docs/benchmarks.md, the PGM reader, and the
bench tables from the JSON runs write."""
import json
import math
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "src"))
from flock_slam_tools import bench_tables, maps  # noqa: E402


def write_map(folder, name, image, resolution=0.05, origin=(0.0, 0.0)):
    h, w = image.shape
    with open(os.path.join(folder, name + ".pgm"), "wb") as f:
        f.write(b"P5\n# made by a test\n%d %d\n255\n" % (w, h))
        f.write(image.astype(np.uint8).tobytes())
    with open(os.path.join(folder, name + ".yaml"), "w") as f:
        f.write("image: %s.pgm\nresolution: %g\norigin: [%g, %g, 0.0]\n" % (name, resolution, origin[0], origin[1]))
    return os.path.join(folder, name + ".yaml")


def room(size=60, wall=10):
    """A square room: walls (0) on a ring `wall` pixels in, free (254) inside, unknown (205) outside."""
    image = np.full((size, size), 205, dtype=np.uint8)
    image[wall:size - wall, wall:size - wall] = 254
    image[wall, wall:size - wall] = image[size - wall - 1, wall:size - wall] = 0
    image[wall:size - wall, wall] = image[wall:size - wall, size - wall - 1] = 0
    return image


def test_read_pgm_reads_what_was_written_and_refuses_a_short_file(tmp_path):
    image = room()
    write_map(str(tmp_path), "m", image)
    assert (maps.read_pgm(str(tmp_path / "m.pgm")) == image).all()
    (tmp_path / "short.pgm").write_bytes(b"P5\n4 4\n255\n" + bytes(10))
    with pytest.raises(ValueError, match="pixels"):
        maps.read_pgm(str(tmp_path / "short.pgm"))


def test_a_map_of_the_world_agrees_and_a_shifted_or_turned_one_does_not(tmp_path):
    world = write_map(str(tmp_path), "world", room())
    same = write_map(str(tmp_path), "same", room())
    assert maps.agreement(same, world, (0.0, 0.0, 0.0)) == pytest.approx(1.0)
    # A map frame 1 cell off: its walls are within the 2-pixel tolerance; only
    # the free cells beside one wall now lie on it (1 column of 38).
    assert 0.95 < maps.agreement(same, world, (0.05, 0.0, 0.0)) < 1.0
    # 0.5 m off (10 cells): the map's walls fall in the world's free space and its free cells on walls.
    shifted = maps.agreement(same, world, (0.5, 0.0, 0.0))
    assert shifted < 0.95
    # Turned 45 degrees about the room's centre (1.5, 1.5): x' = c + R (x - c).
    c, a = 1.5, math.radians(45)
    turned = maps.agreement(same, world, (c - (math.cos(a) * c - math.sin(a) * c), c - (math.sin(a) * c + math.cos(a) * c), a))
    assert turned < 0.9
    # A map with no known cell agrees with nothing.
    blank = write_map(str(tmp_path), "blank", np.full((20, 20), 205, dtype=np.uint8))
    assert maps.agreement(blank, world, (0.0, 0.0, 0.0)) == 0.0


def test_the_demo_summary_and_odometry_rows_format_the_json(tmp_path):
    (tmp_path / "slam").mkdir()
    (tmp_path / "odometry_ate.json").write_text(json.dumps({"ate_m": {"rmse": 0.4567}}))
    (tmp_path / "slam_ate.json").write_text(json.dumps({"ate_m": {"rmse": 0.0321}}))
    (tmp_path / "slam" / "summary.json").write_text(json.dumps(
        {"per_scan_ms_median": 1.234, "per_scan_ms_p99": 5.678, "peak_rss_mb": 31.2}))
    lines = bench_tables.demo_summary(str(tmp_path))
    assert lines[1].endswith("ATE RMSE 0.457 m")
    assert "0.032 m, 1.23 ms/scan median CPU (p99 5.68), peak RSS 31 MB" in lines[2]
    (tmp_path / "r.json").write_text(json.dumps({"label": "aces", "relations": 10, "unmatched": 1,
                                                 "trans_m": {"mean": 0.05, "std": 0.01},
                                                 "rot_deg": {"mean": 1.5, "std": 0.25}}))
    assert bench_tables.odometry_relations_row(str(tmp_path / "r.json")) == ["| aces | 10 (1 unmatched) | 0.050 ± 0.010 | 1.50 ± 0.25 |"]
    assert bench_tables.main(["no_such_table"]) == 2


def test_the_slam_table_averages_over_seeds_and_skips_missing_runs(tmp_path):
    for seed, (t, ms) in {"1": (0.02, 1.0), "2": (0.04, 3.0)}.items():
        d = tmp_path / "tbm" / "intel" / ("seed" + seed)
        d.mkdir(parents=True)
        (d / "relations.json").write_text(json.dumps({"trans_m": {"mean": t}, "rot_deg": {"mean": 1.0}}))
        (d / "summary.json").write_text(json.dumps({"per_scan_ms_median": ms, "peak_rss_mb": 30 + ms}))
    lines = bench_tables.slam_table(str(tmp_path), ["tbm"], ["1", "2", "3"])
    assert lines[2:] == ["| tbm | intel | 2 | 0.030 ± 0.010 | 1.00 ± 0.00 | 2.00 | 33 |"]


def test_merge_errors_compare_each_merge_with_the_robots_true_frames():
    # robot1's map frame at (9, 5, 0), robot2's at (21, 15, pi): robot1's frame in robot2's is (12, 10, pi).
    frames = {"robot1": (9.0, 5.0, 0.0), "robot2": (21.0, 15.0, math.pi)}
    reports = [
        {"accepted": True, "computed_by": "robot2", "agent_a": "robot1", "agent_b": "robot2", "relative_pose": [11.85, 10.0, math.pi]},
        {"accepted": True, "computed_by": "robot2", "agent_a": "robot2", "agent_b": "robot1", "relative_pose": [0.0, 0.05, 0.0]},
        {"accepted": False, "computed_by": "robot2", "agent_a": "robot1", "agent_b": "robot2", "relative_pose": [0.0, 0.0, 0.0]},
    ]
    errors = bench_tables.merge_errors(reports, frames)
    assert len(errors) == 2
    assert abs(errors[0] - 0.15) < 1e-9
    assert abs(errors[1] - math.hypot(12.0, 9.95)) < 1e-9  # the mirror: 15.5 m off
    assert bench_tables.relation_error((1.0, 2.0, 3.1), (1.0, 2.0, -3.1))[1] < 0.1  # the turn wraps
