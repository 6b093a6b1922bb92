"""Tests of scripts/flock_eval: the relations metric, ATE/RPE, alignment,
stamp handling and bad input."""
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(ROOT, "scripts", "flock_eval")
sys.path.insert(0, os.path.join(ROOT, "src"))
from flock_slam_tools import evaluation as fe  # noqa: E402


def write_tum(path, stamps_ns, xy, yaw):
    with open(path, "w") as f:
        f.write("# t x y z qx qy qz qw\n")
        for t, (x, y), a in zip(stamps_ns, xy, yaw):
            f.write("%d.%09d %.9f %.9f 0 0 0 %.12f %.12f\n" % (t // 10 ** 9, t % 10 ** 9, x, y, math.sin(a / 2), math.cos(a / 2)))


def compose(p, q):
    c, s = math.cos(p[2]), math.sin(p[2])
    return (p[0] + c * q[0] - s * q[1], p[1] + s * q[0] + c * q[1], p[2] + q[2])


def circle_trajectory(n=200):
    stamps = [1000 * 10 ** 9 + i * 200000000 for i in range(n)]
    angle = np.linspace(0, 2 * math.pi, n)
    xy = np.stack([5 * np.cos(angle), 5 * np.sin(angle)], axis=1)
    yaw = angle + math.pi / 2
    return stamps, xy, yaw


def test_parse_stamp_is_exact():
    assert fe.parse_stamp_ns("976052905.167303") == 976052905167303000
    assert fe.parse_stamp_ns("976052857.337530017") == 976052857337530017
    assert fe.parse_stamp_ns("5") == 5 * 10 ** 9
    assert fe.parse_stamp_ns("0.0000000015") == 2
    for bad in ["", ".", "1e9", "a.b", "1.2.3"]:
        with pytest.raises(ValueError):
            fe.parse_stamp_ns(bad)


def test_relations_metric_on_known_errors(tmp_path):
    # Reference relations are exact; the estimate adds a known error to each.
    stamps, xy, yaw = circle_trajectory()
    truth = fe.Trajectory(stamps, xy, yaw)
    relations = []
    for i in range(0, 190, 3):
        for j in (i + 1, i + 7):
            d_xy, d_yaw = fe.between(truth.xy[i], truth.yaw[i], truth.xy[j], truth.yaw[j])
            relations.append((stamps[i], stamps[j], d_xy[0], d_xy[1], float(d_yaw)))
    exact = fe.relations_metric(truth, relations)
    assert exact["matched"] == len(relations) and exact["unmatched"] == 0
    assert exact["trans_m"]["mean"] < 1e-9 and exact["rot_deg"]["mean"] < 1e-9

    # Shift the reference of every relation by 0.1 m forward and 2 degrees:
    # every relation error is exactly (0.1 m, 2 deg), whatever the pose.
    shifted = []
    for t1, t2, x, y, a in relations:
        p = compose((x, y, a), (0.0, 0.0, math.radians(2)))
        p = compose(p, (0.1, 0.0, 0.0))
        shifted.append((t1, t2, p[0], p[1], p[2]))
    report = fe.relations_metric(truth, shifted)
    assert report["trans_m"]["mean"] == pytest.approx(0.1, abs=1e-9)
    assert report["trans_m"]["std"] == pytest.approx(0.0, abs=1e-9)
    assert report["rot_deg"]["mean"] == pytest.approx(2.0, abs=1e-9)
    assert report["trans_sq_m2"]["mean"] == pytest.approx(0.01, abs=1e-9)

    # Half the relations with 0.3 m, half with 0.1 m: mean 0.2, std 0.1.
    mixed = []
    for k, (t1, t2, x, y, a) in enumerate(relations):
        p = compose((x, y, a), (0.3 if k % 2 else 0.1, 0.0, 0.0))
        mixed.append((t1, t2, p[0], p[1], p[2]))
    report = fe.relations_metric(truth, mixed)
    assert report["trans_m"]["mean"] == pytest.approx(0.2, abs=1e-9)
    assert report["trans_m"]["std"] == pytest.approx(0.1, abs=1e-9)


def test_relations_metric_does_not_depend_on_the_global_frame():
    stamps, xy, yaw = circle_trajectory()
    truth = fe.Trajectory(stamps, xy, yaw)
    moved_xy, moved_yaw = fe.transform(truth.xy, truth.yaw, 1.1, np.array([30.0, -7.0]))
    moved = fe.Trajectory(stamps, moved_xy, moved_yaw)
    relations = [(stamps[i], stamps[i + 5], 0.3, 0.1, 0.2) for i in range(0, 150, 5)]
    a, b = fe.relations_metric(truth, relations), fe.relations_metric(moved, relations)
    assert a["trans_m"]["mean"] == pytest.approx(b["trans_m"]["mean"], abs=1e-9)
    assert a["rot_deg"]["mean"] == pytest.approx(b["rot_deg"]["mean"], abs=1e-9)


def test_unmatched_relations_are_counted_not_dropped():
    stamps, xy, yaw = circle_trajectory()
    truth = fe.Trajectory(stamps, xy, yaw)
    relations = [(stamps[0], stamps[1], 0, 0, 0), (stamps[0] + 5 * 10 ** 6, stamps[1], 0, 0, 0),
                 (stamps[2], 10 ** 9, 0, 0, 0)]
    report = fe.relations_metric(truth, relations, tolerance_s=0.001)
    assert report["relations"] == 3
    assert report["matched"] == 1
    assert report["unmatched"] == 2
    assert len(report["unmatched_first"]) == 2
    # Within tolerance, a slightly different stamp still matches.
    assert fe.relations_metric(truth, relations, tolerance_s=0.01)["matched"] == 2


def test_ate_alignment_recovers_a_rigid_motion():
    stamps, xy, yaw = circle_trajectory()
    gt = fe.Trajectory(stamps, xy, yaw)
    est_xy, est_yaw = fe.transform(gt.xy, gt.yaw, -0.7, np.array([3.0, 4.0]))
    est = fe.Trajectory(stamps, est_xy, est_yaw)
    report = fe.ate_metric(est, gt, align="se2")
    assert report["ate_m"]["rmse"] < 1e-9
    assert report["heading_deg"]["rmse"] < 1e-6
    assert report["alignment"]["theta_rad"] == pytest.approx(0.7, abs=1e-9)
    assert fe.ate_metric(est, gt, align="first")["ate_m"]["rmse"] < 1e-9
    assert fe.ate_metric(est, gt, align="none")["ate_m"]["rmse"] > 1.0
    assert report["rpe"]["trans_m"]["rmse"] < 1e-9


def test_ate_of_a_known_offset():
    stamps, xy, yaw = circle_trajectory()
    gt = fe.Trajectory(stamps, xy, yaw)
    # Alternating +-0.05 m perpendicular offsets: alignment cannot remove them.
    normal = np.stack([np.cos(gt.yaw - math.pi / 2), np.sin(gt.yaw - math.pi / 2)], axis=1)
    sign = np.where(np.arange(len(gt)) % 2 == 0, 1.0, -1.0)[:, None]
    est = fe.Trajectory(stamps, gt.xy + 0.05 * sign * normal, gt.yaw)
    report = fe.ate_metric(est, gt, align="none")
    assert report["ate_m"]["rmse"] == pytest.approx(0.05, abs=1e-9)
    assert fe.ate_metric(est, gt, align="se2")["ate_m"]["rmse"] == pytest.approx(0.05, abs=2e-3)


def test_rpe_of_a_scale_error():
    stamps, xy, yaw = circle_trajectory(400)
    gt = fe.Trajectory(stamps, xy, yaw)
    est = fe.Trajectory(stamps, gt.xy * 1.1, gt.yaw)  # 10 % longer everywhere
    report = fe.ate_metric(est, gt, align="none", delta_s=1.0)
    step = np.linalg.norm(gt.xy[5] - gt.xy[0])  # 1 s = 5 poses apart
    assert report["rpe"]["trans_m"]["mean"] == pytest.approx(0.1 * step, rel=1e-6)


def test_bad_input_is_reported_with_file_and_line(tmp_path):
    cases = {
        "fields.tum": "1.0 0 0 0 0 0 1\n",
        "number.tum": "1.0 x 0 0 0 0 0 1\n",
        "stamp.tum": "1e3 0 0 0 0 0 0 1\n",
        "quat.tum": "1.0 0 0 0 0 0 0 2\n",
        "empty.tum": "# nothing\n",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(fe.EvalError) as error:
            fe.read_tum(str(path))
        assert str(path) in str(error.value)
    bad = tmp_path / "bad.relations"
    bad.write_text("1.0 2.0 0 0 0 0 0 0\n1.0 2.0 0 0 0 0 0\n")
    with pytest.raises(fe.EvalError, match=r"bad.relations:2"):
        fe.read_relations(str(bad))
    with pytest.raises(fe.EvalError, match="cannot read"):
        fe.read_tum(str(tmp_path / "missing.tum"))


def run_cli(*args):
    return subprocess.run(["/usr/bin/python3", SCRIPT] + list(args), capture_output=True, text=True)


def test_cli_writes_json_and_plots(tmp_path):
    stamps, xy, yaw = circle_trajectory()
    write_tum(tmp_path / "gt.tum", stamps, xy, yaw)
    write_tum(tmp_path / "est.tum", stamps, xy + 0.02, yaw)
    result = run_cli("ate", "--gt", str(tmp_path / "gt.tum"), "--est", str(tmp_path / "est.tum"),
                     "--align", "none", "--json", str(tmp_path / "r.json"), "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    assert "ATE RMSE" in result.stdout
    report = json.loads((tmp_path / "r.json").read_text())
    assert report["ate_m"]["rmse"] == pytest.approx(0.02 * math.sqrt(2), abs=1e-6)
    for png in ("trajectory.png", "error_over_time.png"):
        assert (tmp_path / "plots" / png).stat().st_size > 1000

    with open(tmp_path / "r.relations", "w") as f:
        for i in range(0, 100, 10):
            f.write("%d.%09d %d.%09d 0.5 0 0 0 0 0\n" % (stamps[i] // 10 ** 9, stamps[i] % 10 ** 9,
                                                          stamps[i + 1] // 10 ** 9, stamps[i + 1] % 10 ** 9))
    result = run_cli("relations", "--relations", str(tmp_path / "r.relations"), "--est", str(tmp_path / "gt.tum"),
                     "--json", str(tmp_path / "rel.json"), "--plots", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "rel.json").read_text())
    assert report["matched"] == 10 and report["unmatched"] == 0
    assert (tmp_path / "plots" / "relations_histogram.png").exists()


def test_cli_fails_clearly(tmp_path):
    result = run_cli("ate", "--gt", str(tmp_path / "none.tum"), "--est", str(tmp_path / "none.tum"))
    assert result.returncode == 1
    assert "cannot read trajectory file" in result.stderr
    assert "Traceback" not in result.stderr
    assert run_cli("ate").returncode == 2
    assert run_cli("unknown").returncode == 2


FREIBURG = os.environ.get("FLOCK_DATASETS", os.path.join(ROOT, "..", "shared", "datasets")) + "/freiburg"


@pytest.mark.skipif(not os.path.exists(FREIBURG + "/mit-csail.relations"),
                    reason="Freiburg datasets not found (set FLOCK_DATASETS)")
def test_freiburg_relations_parse_and_all_have_stamps():
    for name, count in (("intel", 2984), ("aces", 1279), ("fr079", 1685), ("mit-csail", 1172)):
        relations = fe.read_relations(os.path.join(FREIBURG, name + ".relations"))
        assert len(relations) == count


def test_ground_truth_as_t_x_y_theta_with_header_commas_and_microseconds(tmp_path):
    stamps, xy, yaw = circle_trajectory(20)
    stamps = [t + 1295878707 * 10 ** 9 for t in stamps]  # an epoch, as real logs carry
    gt = tmp_path / "gt.txt"
    with open(gt, "w") as f:
        f.write("time,x,y,theta\n")
        for t, (x, y), a in zip(stamps, xy, yaw):
            f.write("%d,%.9f,%.9f,%.12f\n" % (t // 1000, x, y, a))  # integer microseconds
    g = fe.read_ground_truth(str(gt))
    assert list(g.stamps) == stamps
    assert np.allclose(g.xy, xy) and np.allclose(g.yaw, yaw)
    tum = tmp_path / "gt.tum"
    write_tum(str(tum), stamps, xy, yaw)
    assert np.allclose(fe.read_ground_truth(str(tum)).xy, xy)  # 8 fields: TUM
    rpy = tmp_path / "gt_rpy.txt"
    rpy.write_text("".join("%d.%09d %.9f %.9f 0 0 0 %.12f\n" % (t // 10 ** 9, t % 10 ** 9, x, y, a)
                           for t, (x, y), a in zip(stamps, xy, yaw)))
    assert np.allclose(fe.read_ground_truth(str(rpy)).yaw, yaw)  # 7 fields: the yaw is the last
    for text in ["1.0 2.0 3.0\n", "1.0 2.0 3.0 4.0 5.0\n"]:  # unknown layouts: an error, not a guess
        bad = tmp_path / "bad.txt"
        bad.write_text(text)
        with pytest.raises(fe.EvalError, match="bad.txt:1"):
            fe.read_ground_truth(str(bad))


def test_thesis_metric_mean_and_spread_over_runs(tmp_path):
    stamps, xy, yaw = circle_trajectory(100)
    gt = fe.Trajectory(stamps, xy, yaw)
    runs = []
    for offset in (0.1, 0.3):  # a constant sideways error of 0.1 m and 0.3 m: RMSE = offset
        # Shifted radially outwards: SE(2) alignment cannot remove a change of radius.
        r = 5.0 + offset
        angle = np.linspace(0, 2 * math.pi, 100)
        runs.append(fe.Trajectory(stamps, np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1), yaw))
    report = fe.thesis_metric(runs, gt, align="none")
    assert report["rmse_m"] == pytest.approx([0.1, 0.3], abs=1e-9)
    assert report["mean_rmse_m"] == pytest.approx(0.2)
    assert report["spread_m"] == pytest.approx(math.sqrt(0.01 + 0.01))  # eq. 5.3 as printed
    assert report["std_m"] == pytest.approx(0.1)


def test_thesis_metric_compares_the_laser_when_the_truth_is_of_the_laser():
    # Driving along a line, turned left and back in place at every step: the
    # laser's offset from the base changes direction with the heading.
    stamps = [1000 * 10 ** 9 + i * 100000000 for i in range(100)]
    xy = np.stack([0.1 * np.arange(100), np.zeros(100)], axis=1)
    yaw = (np.arange(100) % 2) * math.pi / 2
    base = fe.Trajectory(stamps, xy, yaw)
    laser = fe.offset_trajectory(base, (0.275, 0.0, 0.0))
    # A base trajectory against a laser ground truth: an error no rigid alignment removes ...
    assert fe.thesis_metric([base], laser)["rmse_m"][0] > 0.1
    # ... gone once the estimate is moved to the laser.
    assert fe.thesis_metric([base], laser, offset=(0.275, 0.0, 0.0))["rmse_m"][0] < 1e-9
