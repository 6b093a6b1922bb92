"""./flock import-properties: slam-constructor .properties files become a
config/slam.yaml that flock_offline loads; the first definition of a key
wins (across files and across an include); every key without a counterpart
is listed; malformed input is an error naming the file and line."""
import json
import os
import subprocess

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FLOCK = os.path.join(ROOT, "flock")


def run(*args):
    return subprocess.run([FLOCK] + [str(a) for a in args], capture_output=True, text=True, timeout=120)


@pytest.fixture(autouse=True)
def built():
    if not os.path.exists(os.path.join(ROOT, ".ws", "devel", "setup.bash")):
        pytest.skip("the workspace is not built (make build)")


def write(path, text):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


@pytest.fixture
def properties(tmp_path):
    # Written here from the keys slam-constructor documents for vinySLAM.
    write(tmp_path / "common" / "mc.properties",
          "slam/scmtch/type=MC\n"
          "slam/scmtch/MC/dispersion/translation=0.2\n"
          "slam/scmtch/MC/dispersion/rotation=0.1\n"
          "slam/scmtch/MC/dispersion/failed_attempts_limit=20\n"
          "slam/scmtch/MC/attempts_limit=100\n")
    base = write(tmp_path / "viny.properties",
                 "# vinySLAM on a 10 cm grid\n"
                 "slam/scmtch/MC/attempts_limit=300\n"      # before the include: wins over it
                 "<common/mc.properties>\n"
                 "slam/cell/type=vinyDS\n"
                 "slam/map/meters_per_cell=0.1\n"
                 "slam/map/height_in_meters=10\n"
                 "slam/mapping/blur=0.2\n"
                 "slam/mapping/grid/area/type=tbm_consistent\n"
                 "slam/occupancy_estimator/base_occupied/prob=0.9\n"
                 "slam/occupancy_estimator/base_empty/qual=0.004\n"
                 "slam/scmtch/spe/wmpp/weighting/type=even\n"
                 "slam/scmtch/MC/seed=42\n"
                 "in/odometry/ros/tf/enabled=true\n")
    override = write(tmp_path / "mine.properties", "slam/map/meters_per_cell=0.05\nslam/cell/type=base\n")
    return tmp_path, base, override


def test_maps_the_keys_with_the_first_definition_winning(properties):
    tmp, base, override = properties
    done = run("import-properties", override, base)
    assert done.returncode == 0, done.stderr
    config = yaml.safe_load(done.stdout)
    assert config["cell_size_m"] == 0.05        # the first file wins over the second
    assert config["cell_model"] == "bayes"      # base -> bayes
    m = config["matcher"]
    assert m["budget_evaluations"] == 300       # set before the include: wins over it
    assert m["sigma_translation_m"] == 0.2 and m["sigma_rotation_rad"] == 0.1
    assert m["failures_per_level"] == 20
    assert config["seed"] == 42
    assert config["map_update"] == {"blur_m": 0.2, "hit_probability": 0.9, "free_quality": 0.004}
    assert config["scan_points"] == {"weighted": False}
    assert config["use_odometry"] is True
    # Every key without a counterpart is named, with where it was set.
    assert "not mapped: slam/map/height_in_meters=10" in done.stderr
    assert "not mapped: slam/mapping/grid/area/type=tbm_consistent" in done.stderr
    assert "viny.properties:6" in done.stderr
    assert "keys mapped, 2 not" in done.stderr
    # The second file alone: its own cell type.
    alone = yaml.safe_load(run("import-properties", base).stdout)
    assert alone["cell_model"] == "tbm" and alone["cell_size_m"] == 0.1


def test_the_config_written_runs_flock_offline(properties, tmp_path):
    _, base, _ = properties
    config = tmp_path / "imported.yaml"
    config.write_text(run("import-properties", base).stdout)
    if not os.path.exists(os.path.join(ROOT, ".ws", "devel", "lib", "flock_slam", "flock_offline")):
        pytest.skip("flock_offline is not built")
    done = run("offline", "--bag", os.path.join(ROOT, "bags", "sim_single.bag"), "--config", config,
               "--out", tmp_path / "out", "--max-scans", 5)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["cell_size_m"] == pytest.approx(0.1)


def test_bad_input_names_file_and_line(tmp_path):
    bad = write(tmp_path / "bad.properties", "slam/map/meters_per_cell=0.1\njust words\n")
    done = run("import-properties", bad)
    assert done.returncode == 1
    assert "bad.properties:2" in done.stderr
    loop = write(tmp_path / "loop.properties", "<loop.properties>\n")
    assert "includes itself" in run("import-properties", loop).stderr
    nan = write(tmp_path / "nan.properties", "slam/map/meters_per_cell=fine\n")
    assert "not a number" in run("import-properties", nan).stderr
    assert run("import-properties", tmp_path / "missing.properties").returncode == 1
    assert run("import-properties").returncode == 2
