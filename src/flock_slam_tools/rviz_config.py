"""rviz on a flock_slam rviz config, fitted to the robot being shown: the
Scan display listens to --scan-topic, the view follows --base-frame (its
Target Frame: the robot stays in the picture as it drives) and the fixed
frame is --map-frame. The fitted copy goes to $ROS_HOME/flock_slam/ (the
config itself is not touched), then rviz replaces this process. Used by
launch/replay.launch; by hand:

  flock_rviz --config rviz/flock_slam.rviz --scan-topic /robot1/scan --base-frame robot1/base_link
"""
import argparse
import os
import sys

import yaml


def fit(config, scan_topic, base_frame, map_frame):
    visual = config.get("Visualization Manager", {})
    for display in visual.get("Displays", []):
        if display.get("Class") == "rviz/LaserScan" and scan_topic:
            display["Topic"] = scan_topic
    if map_frame:
        visual.setdefault("Global Options", {})["Fixed Frame"] = map_frame
    view = visual.setdefault("Views", {}).setdefault("Current", {})
    if base_frame:
        view["Target Frame"] = base_frame
        # The view's offset is now from the robot: centred on it.
        for key in ("X", "Y"):
            if key in view:
                view[key] = 0
    return config


def main():
    argv = [a for a in sys.argv[1:] if ":=" not in a]  # roslaunch's remappings are rviz's business
    parser = argparse.ArgumentParser(prog="flock_rviz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True)
    parser.add_argument("--scan-topic", default="")
    parser.add_argument("--base-frame", default="")
    parser.add_argument("--map-frame", default="")
    args = parser.parse_args(argv)
    with open(args.config) as f:
        config = yaml.safe_load(f)
    config = fit(config, args.scan_topic, args.base_frame, args.map_frame)
    folder = os.path.join(os.environ.get("ROS_HOME", os.path.expanduser("~/.ros")), "flock_slam")
    os.makedirs(folder, exist_ok=True)
    out = os.path.join(folder, "rviz-%d.rviz" % os.getpid())
    with open(out, "w") as f:
        yaml.safe_dump(config, f, default_flow_style=False, sort_keys=False)
    rest = [a for a in sys.argv[1:] if ":=" in a]
    os.execvp("rviz", ["rviz", "-d", out] + rest)


if __name__ == "__main__":
    main()
