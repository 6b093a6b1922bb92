"""flock_eval: accuracy of a trajectory.

  flock_eval ate --gt GT.tum --est EST.tum [--align se2|first|none] [--delta S]
  flock_eval relations --relations FILE --est EST.tum
  common: [--tolerance S] [--json FILE] [--plots DIR] [--label NAME]

ate        absolute trajectory error (RMSE of position after alignment) and
           relative pose error over --delta seconds, against a TUM ground truth.
relations  the Freiburg SLAM benchmark's metric (Kuemmerle et al. 2009): for
           each reference relation (t1, t2, dx, dy, dyaw) the estimated
           relation x_t1^-1 + x_t2 is compared with it; mean and standard
           deviation of the absolute translational (m) and rotational (deg)
           errors and of their squares. Relations whose stamps have no pose
           in the estimate are counted and reported, never silently dropped.

Stamps are matched to the nearest pose within --tolerance seconds (ate:
0.01, relations: 0.001). Exit status: 0 ok, 1 bad input, 2 usage.
"""
import argparse
import json
import math
import os
import sys

import numpy as np


class EvalError(Exception):
    """Bad input: a message for the user, no traceback."""


# --- input -------------------------------------------------------------------

def parse_stamp_ns(text):
    """Decimal seconds to integer nanoseconds, exactly (no float on the way)."""
    sign = 1
    if text and text[0] in "+-":
        sign = -1 if text[0] == "-" else 1
        text = text[1:]
    whole, _, frac = text.partition(".")
    if (not whole and not frac) or not (whole or "0").isdigit() or (frac and not frac.isdigit()):
        raise ValueError("not a time stamp: %r" % text)
    frac_ns = int((frac + "000000000")[:9]) if frac else 0
    if len(frac) > 9 and frac[9] >= "5":
        frac_ns += 1
    return sign * (int(whole or "0") * 1000000000 + frac_ns)


def _open_lines(path, what):
    try:
        with open(path) as f:
            return f.readlines()
    except OSError as error:
        raise EvalError("cannot read %s file '%s': %s" % (what, path, error.strerror))


class Trajectory:
    """Stamped SE(2) poses sorted by stamp: stamps (int64 ns), xy (n x 2), yaw (n)."""

    def __init__(self, stamps, xy, yaw):
        order = np.argsort(stamps, kind="stable")
        self.stamps = np.asarray(stamps, dtype=np.int64)[order]
        self.xy = np.asarray(xy, dtype=float).reshape(-1, 2)[order]
        self.yaw = np.asarray(yaw, dtype=float)[order]

    def __len__(self):
        return len(self.stamps)


def read_tum(path):
    stamps, xy, yaw = [], [], []
    for number, line in enumerate(_open_lines(path, "trajectory"), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = text.split()
        try:
            if len(fields) != 8:
                raise ValueError("expected 8 fields 'stamp x y z qx qy qz qw', got %d" % len(fields))
            stamp = parse_stamp_ns(fields[0])
            x, y, _, qx, qy, qz, qw = (float(v) for v in fields[1:])
            if not all(math.isfinite(v) for v in (x, y, qx, qy, qz, qw)):
                raise ValueError("non-finite value")
            if abs(math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) - 1.0) > 1e-3:
                raise ValueError("quaternion is not unit length")
        except ValueError as error:
            raise EvalError("%s:%d: %s: %r" % (path, number, error, text))
        stamps.append(stamp)
        xy.append((x, y))
        yaw.append(math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)))
    if not stamps:
        raise EvalError("trajectory file '%s' has no poses" % path)
    return Trajectory(stamps, xy, yaw)


def read_ground_truth(path, fmt="auto"):
    """A ground-truth trajectory, one pose a line (whitespace or commas):
    TUM 't x y z qx qy qz qw' (8 fields), 't x y z roll pitch yaw' (7) or
    't x y theta' (4) — the layouts a per-scan planar ground truth such as
    the MIT Stata Center's may come in (docs/mit_stata.md: its exact columns
    are not documented in the sources reachable here). Any other field count
    is an error naming the file and line, never a guess. 'xyt' forces 4.
    Stamps in seconds; integer stamps are taken as an epoch's ns (above
    1e17), us (above 1e14) or ms (above 1e11). Comment lines (#) and a non-numeric header line are skipped."""
    if fmt not in ("auto", "tum", "xyt"):
        raise EvalError("--gt-format must be auto, tum or xyt, not %r" % fmt)
    lines = _open_lines(path, "ground-truth")
    rows = [(n, l.strip().replace(",", " ").split()) for n, l in enumerate(lines, 1)
            if l.strip() and not l.strip().startswith("#")]
    if rows and rows[0][1] and not rows[0][1][0].replace(".", "", 1).lstrip("+-").isdigit():
        rows = rows[1:]  # a header
    if not rows:
        raise EvalError("ground-truth file '%s' has no poses" % path)
    if fmt == "tum" or (fmt == "auto" and len(rows[0][1]) == 8):
        return read_tum(path)
    stamps, xy, yaw = [], [], []
    for number, fields in rows:
        try:
            if len(fields) not in ((4,) if fmt == "xyt" else (4, 7)):
                raise ValueError("expected 't x y theta' (4 fields), 't x y z roll pitch yaw' (7) or TUM (8), "
                                 "got %d fields" % len(fields))
            stamp = parse_stamp_ns(fields[0])
            if "." not in fields[0]:
                whole = int(fields[0])
                if whole > 10 ** 17:
                    stamp = whole
                elif whole > 10 ** 14:
                    stamp = whole * 1000
                elif whole > 10 ** 11:
                    stamp = whole * 1000000
            x, y = float(fields[1]), float(fields[2])
            theta = float(fields[6] if len(fields) == 7 else fields[3])
            if not all(math.isfinite(v) for v in (x, y, theta)):
                raise ValueError("non-finite value")
        except ValueError as error:
            raise EvalError("%s:%d: %s: %r" % (path, number, error, " ".join(fields)))
        stamps.append(stamp)
        xy.append((x, y))
        yaw.append(theta)
    return Trajectory(stamps, xy, yaw)


def offset_trajectory(est, offset):
    """Each pose moved by a fixed offset (x, y, theta) in its own frame: e.g.
    the base's poses to the laser's, against a ground truth of the laser."""
    ox, oy, oth = offset
    c, s = np.cos(est.yaw), np.sin(est.yaw)
    xy = est.xy + np.stack([c * ox - s * oy, s * ox + c * oy], axis=1)
    return Trajectory(est.stamps, xy, est.yaw + oth)


def thesis_metric(ests, gt, tolerance_s=0.01, align="se2", offset=None):
    """The thesis's metric (eq. 5.1-5.3): each run's position RMSE against
    the ground truth, their mean over the runs and their spread. Eq. 5.1 is
    printed without the 1/n under the root, which would make it grow with
    the number of poses: the RMSE here divides by n. Eq. 5.3 is printed as
    sqrt(sum (RMSE_i - mean)^2): given as 'spread', with the standard
    deviation beside it."""
    if offset is not None:
        ests = [offset_trajectory(e, offset) for e in ests]
    rmse = [ate_metric(est, gt, tolerance_s, align)["ate_m"]["rmse"] for est in ests]
    mean = float(np.mean(rmse))
    return {"runs": len(rmse), "rmse_m": rmse, "mean_rmse_m": mean,
            "spread_m": float(math.sqrt(sum((r - mean) ** 2 for r in rmse))),
            "std_m": float(np.std(rmse)), "align": align}


def read_relations(path):
    """Freiburg relations: 't1 t2 x y z roll pitch yaw' per line."""
    rows = []
    for number, line in enumerate(_open_lines(path, "relations"), 1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        fields = text.split()
        try:
            if len(fields) != 8:
                raise ValueError("expected 8 fields 't1 t2 x y z roll pitch yaw', got %d" % len(fields))
            t1, t2 = parse_stamp_ns(fields[0]), parse_stamp_ns(fields[1])
            x, y, _, _, _, yaw = (float(v) for v in fields[2:])
            if not all(math.isfinite(v) for v in (x, y, yaw)):
                raise ValueError("non-finite value")
        except ValueError as error:
            raise EvalError("%s:%d: %s: %r" % (path, number, error, text))
        rows.append((t1, t2, x, y, yaw))
    if not rows:
        raise EvalError("relations file '%s' has no relations" % path)
    return rows


# --- SE(2) -------------------------------------------------------------------

def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


def between(xy1, yaw1, xy2, yaw2):
    """Pose 2 expressed in pose 1 (x1^-1 + x2), vectorised."""
    d = np.asarray(xy2) - np.asarray(xy1)
    c, s = np.cos(yaw1), np.sin(yaw1)
    return np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1), wrap(
        np.asarray(yaw2) - np.asarray(yaw1))


def associate(stamps, queries, tolerance_ns):
    """Index into `stamps` (sorted) of the nearest stamp to each query, -1 if none within tolerance."""
    queries = np.asarray(queries, dtype=np.int64)
    if len(stamps) == 0:
        return np.full(len(queries), -1)
    right = np.clip(np.searchsorted(stamps, queries), 0, len(stamps) - 1)
    left = np.clip(right - 1, 0, len(stamps) - 1)
    pick = np.where(np.abs(stamps[left] - queries) <= np.abs(stamps[right] - queries), left, right)
    return np.where(np.abs(stamps[pick] - queries) <= tolerance_ns, pick, -1)


def align_se2(source_xy, target_xy):
    """Rotation angle and translation minimising |R p + t - q|^2 (no scale)."""
    p0, q0 = source_xy.mean(axis=0), target_xy.mean(axis=0)
    p, q = source_xy - p0, target_xy - q0
    theta = math.atan2(np.sum(q[:, 1] * p[:, 0] - q[:, 0] * p[:, 1]), np.sum(q[:, 0] * p[:, 0] + q[:, 1] * p[:, 1]))
    c, s = math.cos(theta), math.sin(theta)
    t = q0 - np.array([c * p0[0] - s * p0[1], s * p0[0] + c * p0[1]])
    return theta, t


def transform(xy, yaw, theta, t):
    c, s = math.cos(theta), math.sin(theta)
    return np.stack([c * xy[:, 0] - s * xy[:, 1] + t[0], s * xy[:, 0] + c * xy[:, 1] + t[1]], axis=1), wrap(yaw + theta)


# --- metrics -------------------------------------------------------------------

def _stats(values):
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return {"mean": None, "std": None, "median": None, "max": None, "rmse": None}
    return {"mean": float(values.mean()), "std": float(values.std()), "median": float(np.median(values)),
            "max": float(values.max()), "rmse": float(math.sqrt(np.mean(values ** 2)))}


def relations_metric(est, relations, tolerance_s=0.001):
    """The Freiburg benchmark metric (see the module docstring)."""
    rel = np.array([r[:2] for r in relations], dtype=np.int64)
    ref_xy = np.array([r[2:4] for r in relations], dtype=float)
    ref_yaw = np.array([r[4] for r in relations], dtype=float)
    tolerance_ns = int(round(tolerance_s * 1e9))
    i1 = associate(est.stamps, rel[:, 0], tolerance_ns)
    i2 = associate(est.stamps, rel[:, 1], tolerance_ns)
    ok = (i1 >= 0) & (i2 >= 0)
    dxy, dyaw = between(est.xy[i1[ok]], est.yaw[i1[ok]], est.xy[i2[ok]], est.yaw[i2[ok]])
    # epsilon = delta (-) delta*: its translation has the norm of the difference of the two translations.
    trans = np.linalg.norm(dxy - ref_xy[ok], axis=1)
    rot = np.degrees(np.abs(wrap(dyaw - ref_yaw[ok])))
    unmatched = [(int(a), int(b)) for (a, b), good in zip(rel, ok) if not good]
    return {
        "relations": len(relations),
        "matched": int(ok.sum()),
        "unmatched": len(unmatched),
        "unmatched_first": [["%d.%09d" % divmod(a, 10 ** 9), "%d.%09d" % divmod(b, 10 ** 9)] for a, b in unmatched[:5]],
        "trans_m": _stats(trans),
        "rot_deg": _stats(rot),
        "trans_sq_m2": _stats(trans ** 2),
        "rot_sq_deg2": _stats(rot ** 2),
        "_per_relation": {"t1": rel[ok, 0], "trans": trans, "rot": rot},
    }


def ate_metric(est, gt, tolerance_s=0.01, align="se2", delta_s=1.0):
    """ATE after alignment and RPE over delta_s, on poses matched by stamp."""
    if align not in ("se2", "first", "none"):
        raise EvalError("--align must be se2, first or none, not %r" % align)
    index = associate(gt.stamps, est.stamps, int(round(tolerance_s * 1e9)))
    ok = index >= 0
    if ok.sum() < 2:
        raise EvalError("fewer than two estimated poses have a ground-truth pose within %.3f s" % tolerance_s)
    e_xy, e_yaw, stamps = est.xy[ok], est.yaw[ok], est.stamps[ok]
    g_xy, g_yaw = gt.xy[index[ok]], gt.yaw[index[ok]]
    if align == "se2":
        theta, t = align_se2(e_xy, g_xy)
    elif align == "first":
        theta = float(wrap(g_yaw[0] - e_yaw[0]))
        c, s = math.cos(theta), math.sin(theta)
        t = g_xy[0] - np.array([c * e_xy[0, 0] - s * e_xy[0, 1], s * e_xy[0, 0] + c * e_xy[0, 1]])
    else:
        theta, t = 0.0, np.zeros(2)
    a_xy, a_yaw = transform(e_xy, e_yaw, theta, t)
    position_error = np.linalg.norm(a_xy - g_xy, axis=1)
    heading_error = np.degrees(np.abs(wrap(a_yaw - g_yaw)))
    # RPE: pairs (i, j) with stamp_j the first at least delta_s after stamp_i.
    j = np.searchsorted(stamps, stamps + int(round(delta_s * 1e9)))
    pairs = j < len(stamps)
    i, j = np.nonzero(pairs)[0], j[pairs]
    de_xy, de_yaw = between(e_xy[i], e_yaw[i], e_xy[j], e_yaw[j])
    dg_xy, dg_yaw = between(g_xy[i], g_yaw[i], g_xy[j], g_yaw[j])
    rpe_trans = np.linalg.norm(de_xy - dg_xy, axis=1)
    rpe_rot = np.degrees(np.abs(wrap(de_yaw - dg_yaw)))
    return {
        "poses": len(est),
        "matched": int(ok.sum()),
        "unmatched": int((~ok).sum()),
        "align": align,
        "alignment": {"theta_rad": float(theta), "tx_m": float(t[0]), "ty_m": float(t[1])},
        "ate_m": _stats(position_error),
        "heading_deg": _stats(heading_error),
        "rpe": {"delta_s": delta_s, "pairs": int(len(i)), "trans_m": _stats(rpe_trans), "rot_deg": _stats(rpe_rot)},
        "length_m": float(np.sum(np.linalg.norm(np.diff(g_xy, axis=0), axis=1))),
        "_series": {"stamps": stamps, "est_xy": a_xy, "gt_xy": g_xy, "error": position_error},
    }


# --- output --------------------------------------------------------------------

def _public(report):
    return {k: v for k, v in report.items() if not k.startswith("_")}


def _fmt(stats, scale=1.0, digits=3):
    if stats["mean"] is None:
        return "n/a"
    return "%.*f ± %.*f" % (digits, stats["mean"] * scale, digits, stats["std"] * scale)


def print_ate(report, label):
    a, r = report["ate_m"], report["rpe"]
    print("%s: ATE over %d poses (%s alignment, %.1f m of ground truth)" % (label, report["matched"], report["align"], report["length_m"]))
    print("  ATE RMSE        %.4f m   (mean %.4f, median %.4f, max %.4f)" % (a["rmse"], a["mean"], a["median"], a["max"]))
    print("  heading error   %.3f deg RMSE" % report["heading_deg"]["rmse"])
    if r["pairs"]:
        print("  RPE over %.1f s  %.4f m RMSE, %.3f deg RMSE (%d pairs)" % (r["delta_s"], r["trans_m"]["rmse"], r["rot_deg"]["rmse"], r["pairs"]))
    if report["unmatched"]:
        print("  %d estimated poses had no ground truth within the tolerance" % report["unmatched"])


def print_relations(report, label):
    print("%s: %d of %d relations matched, %d unmatched" % (label, report["matched"], report["relations"], report["unmatched"]))
    print("  translational error  %s m     (squared %s m^2)" % (_fmt(report["trans_m"]), _fmt(report["trans_sq_m2"], digits=4)))
    print("  rotational error     %s deg   (squared %s deg^2)" % (_fmt(report["rot_deg"]), _fmt(report["rot_sq_deg2"])))
    if report["unmatched"]:
        print("  unmatched (first): %s" % ", ".join("%s->%s" % tuple(p) for p in report["unmatched_first"]), file=sys.stderr)


def plot_ate(report, folder, label):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(folder, exist_ok=True)
    s = report["_series"]
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(s["gt_xy"][:, 0], s["gt_xy"][:, 1], "k-", lw=1.5, label="ground truth")
    ax.plot(s["est_xy"][:, 0], s["est_xy"][:, 1], "r-", lw=1, label="%s (%s-aligned)" % (label, report["align"]))
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("%s: ATE RMSE %.3f m" % (label, report["ate_m"]["rmse"]))
    ax.legend()
    ax.grid(alpha=0.3)
    fig.savefig(os.path.join(folder, "trajectory.png"), dpi=100, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 3))
    t = (s["stamps"] - s["stamps"][0]) * 1e-9
    ax.plot(t, s["error"], "r-", lw=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("position error [m]")
    ax.set_title("%s: error over time" % label)
    ax.grid(alpha=0.3)
    fig.savefig(os.path.join(folder, "error_over_time.png"), dpi=100, bbox_inches="tight")
    plt.close(fig)


def plot_relations(report, folder, label):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    os.makedirs(folder, exist_ok=True)
    p = report["_per_relation"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
    axes[0].hist(p["trans"], bins=50, color="tab:red")
    axes[0].set_xlabel("translational error [m]")
    axes[0].set_ylabel("relations")
    axes[1].hist(p["rot"], bins=50, color="tab:blue")
    axes[1].set_xlabel("rotational error [deg]")
    fig.suptitle("%s: %s m, %s deg" % (label, _fmt(report["trans_m"]), _fmt(report["rot_deg"])))
    fig.savefig(os.path.join(folder, "relations_histogram.png"), dpi=100, bbox_inches="tight")
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(8, 3))
    order = np.argsort(p["t1"])
    ax.plot((p["t1"][order] - p["t1"].min()) * 1e-9, p["trans"][order], "r.", ms=2)
    ax.set_xlabel("relation start time [s]")
    ax.set_ylabel("translational error [m]")
    ax.grid(alpha=0.3)
    fig.savefig(os.path.join(folder, "relations_over_time.png"), dpi=100, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="flock eval", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--est", required=True, help="estimated trajectory (TUM)")
    common.add_argument("--tolerance", type=float, help="stamp association tolerance [s]")
    common.add_argument("--json", help="write the figures as JSON here")
    common.add_argument("--plots", help="write PNG plots into this folder")
    common.add_argument("--label", help="name used in the table and plots")
    ate = sub.add_parser("ate", parents=[common], help="ATE and RPE against ground truth")
    ate.add_argument("--gt", required=True, help="ground-truth trajectory (TUM)")
    ate.add_argument("--align", default="se2", help="se2 (default), first or none")
    ate.add_argument("--delta", type=float, default=1.0, help="RPE interval [s] (default 1)")
    rel = sub.add_parser("relations", parents=[common], help="Freiburg relations metric")
    rel.add_argument("--relations", required=True, help="reference relations file")
    th = sub.add_parser("thesis", help="the thesis's metric: RMSE per run, mean and spread over seeded runs (eq. 5.1-5.3)")
    th.add_argument("--gt", required=True, help="ground truth: TUM or 't x y theta' lines")
    th.add_argument("--gt-format", default="auto", help="auto (default), tum or xyt")
    th.add_argument("--est", required=True, nargs="+", help="one trajectory (TUM) per seeded run")
    th.add_argument("--align", default="se2", help="se2 (default), first or none")
    th.add_argument("--est-offset", type=float, nargs=3, metavar=("X", "Y", "THETA"),
                    help="move each estimated pose by this offset in its own frame (a ground truth of the laser: "
                         "the laser's mount, e.g. 0.275 0 0 on the PR2)")
    th.add_argument("--tolerance", type=float, help="stamp association tolerance [s]")
    th.add_argument("--json", help="write the figures as JSON here")
    args = parser.parse_args(argv)
    if args.command == "thesis":
        try:
            report = thesis_metric([read_tum(e) for e in args.est], read_ground_truth(args.gt, args.gt_format),
                                   0.01 if args.tolerance is None else args.tolerance, args.align, args.est_offset)
        except EvalError as error:
            print("flock eval: error: %s" % error, file=sys.stderr)
            return 1
        for path, r in zip(args.est, report["rmse_m"]):
            print("%-50s RMSE %.4f m" % (path, r))
        print("%d runs: mean RMSE %.4f m (eq. 5.2), spread %.4f m (eq. 5.3), std %.4f m"
              % (report["runs"], report["mean_rmse_m"], report["spread_m"], report["std_m"]))
        if args.json:
            with open(args.json, "w") as f:
                json.dump(dict(report, estimates=args.est, ground_truth=args.gt), f, indent=2)
                f.write("\n")
        return 0
    try:
        est = read_tum(args.est)
        label = args.label or os.path.basename(args.est)
        if args.command == "ate":
            report = ate_metric(est, read_tum(args.gt), 0.01 if args.tolerance is None else args.tolerance,
                                args.align, args.delta)
            print_ate(report, label)
            if args.plots:
                plot_ate(report, args.plots, label)
        else:
            report = relations_metric(est, read_relations(args.relations),
                                      0.001 if args.tolerance is None else args.tolerance)
            print_relations(report, label)
            if args.plots:
                plot_relations(report, args.plots, label)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(dict(_public(report), label=label, estimate=args.est), f, indent=2)
                f.write("\n")
    except EvalError as error:
        print("flock eval: error: %s" % error, file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
