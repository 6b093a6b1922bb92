"""A masterless flock on one machine (docs/flock_dds.md): every robot of a
simulated bag gets a ROS master of its own (its own port on 127.0.0.1),
robot.launch (SLAM + handler + flock_dds_link, DDS on loopback, no
multicast) and its own replay of the bag, restricted to its own scan and
odometry. Each master's flock traffic (merge reports, heartbeats, saves,
link statistics) is recorded into OUT/robotK.record.bag and summarised in
OUT/masters.json.

  scripts/flock_masters --bag bags/sim_three.bag [--agents 3] [--seed 1] [--out DIR]
      [--kill robot3@150] [--restart-after 5] [--duration S] [--rate R]

--kill robotK@T  kill -9 robotK's SLAM node and DDS link at bag time T (its
                 master, bag and odometry go on, as on a robot whose
                 software crashed) and start them again --restart-after s
                 later; it resumes from its last autosave.
--netns          each robot in a network namespace of its own (flr1, flr2, ...;
                 10.77.0.K on a veth), joined by scripts/flock_netem_switch
                 in namespace flsw, which delays every frame --delay-ms and
                 drops it with probability --loss: robots "on separate
                 hosts" over a faulty network (needs root; made and removed
                 here). DDS then uses the veth address, 1400-byte datagrams.
--secure         DDS Security on every link: a flock made in OUT/keys
                 (scripts/flock_keys init + add robotK), each robot started
                 with security_dir:= its folder. Without it: security:=off.
--intruder       strangers on the flock's DDS domain for the whole run
                 (flock_dds_intruder): one with no certificate, one with a
                 certificate of another flock's CA, one with the folder of a
                 robot revoked before the start, all listening and
                 injecting heartbeats, rendezvous and merge reports (some
                 under robot1's name), and a "forger", an enrolled robot
                 (robot9) that sends under robot1's name. masters.json says
                 what each received and what the robots accepted of it.
--tamper P       --netns: the switch flips a bit in a fraction P of the
                 datagrams (UDP checksum zeroed): only DDS Security or the
                 envelope's CRC can tell.
--kill robotK@exchange  the same, the moment robotK's first rendezvous is
                 announced on its master: its offer is on its way, the
                 peer computes and replies to a robot that is gone
                 (a large exchange message takes rostopic seconds to
                 decode: the small announcement is the trigger).
"""
import argparse
import json
import random
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import zlib

import yaml

from flock_slam_tools import SOURCE_ROOT as ROOT


# Run inside a robot's environment (and network namespace): prints a JSON list
# of what is not ready yet. argv: agent, peers "a,b", then topic=node-prefix.
PROBE = r"""
import json, sys, time
import rosgraph, rospy
from flock_slam.msg import LinkStats
name, peers, wanted = sys.argv[1], set(filter(None, sys.argv[2].split(","))), sys.argv[3:]
subscribers = dict(rosgraph.Master("/flock_masters_probe").getSystemState()[1])
missing = []
for item in wanted:
    topic, _, node = item.partition("=")
    if not any(n.startswith(node) for n in subscribers.get(topic, [])):
        missing.append("%s not subscribed by %s*" % (topic, node))
heard = set()
if peers:
    rospy.init_node("flock_masters_probe", anonymous=True, disable_signals=True)
    got = []
    rospy.Subscriber("/%s/flock_dds_link/stats" % name, LinkStats, got.append)
    deadline = time.time() + 3.0
    while not got and time.time() < deadline:
        time.sleep(0.05)
    heard = set(got[-1].peers) if got else set()
missing += ["peer %s not heard" % p for p in sorted(peers - heard)]
print(json.dumps(missing))
"""


def wait_ready(robots, watch_victim, timeout_s):
    """Until every robot's SLAM listens to its scans, its recorder to its
    topics, its DDS link hears every other robot (and the kill trigger
    listens to the victim's rendezvous): a slow machine must not lose the
    first seconds of a bag."""
    deadline = time.time() + timeout_s
    pending = {r.name: None for r in robots}
    while pending:
        for r in robots:
            if r.name not in pending:
                continue
            subscribed = {"/%s/scan" % r.name: "/%s/flock_slam" % r.name}
            subscribed.update({t: "/record" for t in r.record_topics()})
            if r is watch_victim:
                subscribed["/flock/rendezvous"] = "/rostopic"
            missing = r.probe(subscribed, [o.name for o in robots if o is not r])
            if missing:
                pending[r.name] = missing
            else:
                del pending[r.name]
        if pending and time.time() > deadline:
            raise RuntimeError("robots not ready after %.0f s: %s" % (timeout_s, json.dumps(pending)))
        if pending:
            time.sleep(0.5)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Robot:
    def __init__(self, name, index, args, bag, rendezvous, out):
        self.name, self.index = name, index
        self.port = free_port()
        self.netns = "flr%d" % (index + 1) if args.netns else None
        self.address = "10.77.0.%d" % (index + 1) if args.netns else "127.0.0.1"
        self.wrap = ["ip", "netns", "exec", self.netns] if self.netns else []
        self.env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % self.port, ROS_IP="127.0.0.1",
                        ROS_HOSTNAME="127.0.0.1", ROS_HOME=os.path.join(out, name + ".ros"))
        self.args, self.bag, self.rendezvous, self.out = args, bag, rendezvous, out
        self.prefix = os.path.join(out, name, "map")
        self.procs = {}
        self.logs = {}

    def _log(self, what):
        if what not in self.logs:
            self.logs[what] = open(os.path.join(self.out, "%s.%s.log" % (self.name, what)), "a")
        return self.logs[what]

    def start_core(self):
        self.procs["core"] = subprocess.Popen(self.wrap + ["roscore", "-p", str(self.port)], env=self.env,
                                              stdout=self._log("roscore"), stderr=subprocess.STDOUT)

    def set_sim_time(self):
        subprocess.run(self.wrap + ["rosparam", "set", "/use_sim_time", "true"], env=self.env, check=True,
                       capture_output=True)

    def master_up(self):
        return subprocess.run(self.wrap + ["rosparam", "get", "/rosdistro"], env=self.env,
                              capture_output=True).returncode == 0

    def probe(self, subscribed, peers):
        """What this robot still lacks before its bag may start: which of the
        topics `subscribed` ({topic: node name prefix}) nobody of that name
        subscribes yet, and which of `peers` its DDS link has not heard."""
        args = [self.name, ",".join(peers)] + ["%s=%s" % kv for kv in subscribed.items()]
        done = subprocess.run(self.wrap + [sys.executable, "-c", PROBE] + args, env=self.env,
                              capture_output=True, text=True, timeout=60)
        if done.returncode != 0:
            return ["probe failed: " + done.stderr.strip()[-300:]]
        return json.loads(done.stdout)

    def start_robot(self):
        seed = self.args.seed + self.index if self.args.seed >= 0 else -1
        peers = "[%s]" % ", ".join(self.args.peer_addresses)
        self.procs["robot"] = subprocess.Popen(
            self.wrap + ["roslaunch", "--wait", "flock_slam", "robot.launch", "agent:=" + self.name,
             "address:=" + self.address, "peers:=" + peers, "domain_id:=%d" % self.args.domain_id,
             "participant_index:=%d" % self.index, "use_sim_time:=true", "rendezvous_file:=" + self.rendezvous,
             "seed:=%d" % seed, "autosave_prefix:=" + self.prefix, "autosave_period_s:=%g" % self.args.autosave_s,
             "max_message_bytes:=%d" % (lossy_datagram(self.args.secure) if self.netns else self.args.max_message_bytes),
             "node_config:=" + self.args.node_config,
             "place_recognition:=%s" % str(self.args.places).lower()] +
            (["security_dir:=" + os.path.join(self.args.keys, "robots", self.name)] if self.args.secure
             else ["security:=off"]),
            env=self.env, stdout=self._log("robot"), stderr=subprocess.STDOUT, start_new_session=True)

    def record_topics(self):
        return ["/flock/merge_reports", "/flock/presence", "/flock/rendezvous", "/%s/flock_slam/saved" % self.name,
                "/%s/flock_dds_link/stats" % self.name, "/%s/flock_slam/pose" % self.name]

    def start_record(self):
        topics = self.record_topics()
        self.procs["record"] = subprocess.Popen(
            self.wrap + ["rosbag", "record", "-q", "-O", os.path.join(self.out, self.name + ".record.bag")] + topics,
            env=self.env, stdout=self._log("record"), stderr=subprocess.STDOUT)

    def start_play(self):
        cmd = ["rosbag", "play", "--clock", "--quiet", "-d", "4", "-r", str(self.args.rate), self.bag,
               "--topics", "/%s/scan" % self.name, "/%s/odom" % self.name, "/tf", "/tf_static"]
        if self.args.duration > 0:
            cmd[2:2] = ["-u", str(self.args.duration)]
        self.procs["play"] = subprocess.Popen(self.wrap + cmd, env=self.env, stdout=self._log("play"), stderr=subprocess.STDOUT)

    def kill_robot(self):
        """kill -9 the robot's nodes (SLAM + handler, DDS link) and their roslaunch."""
        p = self.procs.get("robot")
        for pattern in ["__name:=flock_slam .*%s" % self.name, "__name:=flock_dds_link .*%s" % self.name]:
            subprocess.run(["pkill", "-9", "-f", pattern])
        if p:
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait()

    def stop(self, what):
        p = self.procs.get(what)
        if p and p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def summarise(robots, out):
    import rosbag
    summary = {}
    for r in robots:
        path = os.path.join(out, r.name + ".record.bag")
        info = {"reports": [], "saves": [], "stats": None, "poses": 0, "presence_from": {}, "rendezvous_sources": {}}
        if os.path.exists(path):
            with rosbag.Bag(path) as bag:
                for topic, m, t in bag.read_messages():
                    if topic == "/flock/merge_reports":
                        info["reports"].append({"agent": m.agent_id, "peer": m.peer_id, "accepted": m.accepted,
                                                "reason": m.reason, "match_ms": m.match_ms, "merge_ms": m.merge_ms,
                                                "exchange_ms": m.exchange_ms, "bytes_sent": m.bytes_sent,
                                                "bytes_received": m.bytes_received, "stamp": m.header.stamp.to_sec(),
                                                "relative_pose": [m.relative_pose.x, m.relative_pose.y,
                                                                  m.relative_pose.theta],
                                                "places": {k: getattr(m, k) for k in (
                                                    "places_described", "place_bytes_sent", "places_heard",
                                                    "place_comparisons", "place_candidates",
                                                    "place_verifications", "place_request_bytes")}})
                    elif topic.endswith("/saved"):
                        info["saves"].append({"version": m.map_version, "crc32": m.crc32, "bytes": m.bytes,
                                              "stamp": m.header.stamp.to_sec()})
                    elif topic.endswith("/stats"):
                        info["stats"] = {k: getattr(m, k) for k in m.__slots__ if k != "header"}
                    elif topic.endswith("/pose"):
                        info["poses"] += 1
                    elif topic == "/flock/presence":
                        info["presence_from"][m.agent_id] = info["presence_from"].get(m.agent_id, 0) + 1
                    elif topic == "/flock/rendezvous":
                        info["rendezvous_sources"][m.source] = info["rendezvous_sources"].get(m.source, 0) + 1
        summary[r.name] = info
    return summary


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bag", required=True)
    ap.add_argument("--rendezvous-file", help="default: the bag's .rendezvous.yaml")
    ap.add_argument("--agents", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out/flock_masters")
    ap.add_argument("--rate", type=float, default=1.0)
    ap.add_argument("--duration", type=float, default=0.0, help="seconds of the bag; 0 = all")
    ap.add_argument("--autosave-s", type=float, default=2.0)
    ap.add_argument("--max-message-bytes", type=int, default=65500)
    ap.add_argument("--kill", help="robotK@T: kill -9 robotK's nodes at bag time T")
    ap.add_argument("--restart-after", type=float, default=5.0)
    ap.add_argument("--netns", action="store_true", help="robots in network namespaces over a faulty switch")
    ap.add_argument("--delay-ms", type=float, default=50.0, help="--netns: one-way delay")
    ap.add_argument("--loss", type=float, default=0.1, help="--netns: probability a frame is dropped")
    ap.add_argument("--domain-id", type=int, default=-1,
                    help="the DDS domain (default: a random one in 1..200, away from other runs and real flocks)")
    ap.add_argument("--secure", action="store_true", help="DDS Security on every link (a flock made in OUT/keys)")
    ap.add_argument("--keys", help="--secure: an existing flock folder (./flock keys) with robot1..robotN enrolled")
    ap.add_argument("--intruder", action="store_true",
                    help="strangers (no certificate, another flock's CA, a revoked robot) and a forging robot on the domain")
    ap.add_argument("--tamper", type=float, default=0.0, help="--netns: fraction of datagrams with a bit flipped")
    ap.add_argument("--places", action="store_true",
                    help="place recognition in every robot (robot.launch place_recognition:=true): merges without meeting")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 unless every pair of the schedule merged on both sides and no link rejected anything")
    ap.add_argument("--ready-timeout", type=float, default=180.0,
                    help="wall seconds for the nodes to come up and the links to find each other")
    ap.add_argument("--linger", type=float, default=12.0, help="wall seconds after the bags end (late replies)")
    ap.add_argument("--queue-size", type=int, default=50,
                    help="scans a SLAM node may hold waiting (config/slam_node.yaml has 10 for a live robot): "
                         "on a slow machine a replay falls behind for a while and catches up instead of dropping "
                         "scans; keep it well under the 10 s of odometry the tf buffer holds")
    args = ap.parse_args()
    bag = os.path.abspath(args.bag)
    rendezvous = os.path.abspath(args.rendezvous_file or bag[:-len(".bag")] + ".rendezvous.yaml")
    for path in [bag, rendezvous]:
        if not os.path.exists(path):
            sys.exit("flock_masters: %s does not exist" % path)
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)
    for f in os.listdir(out):
        if f.endswith((".log", ".bag", ".json")):
            os.remove(os.path.join(out, f))
    node_config = yaml.safe_load(open(os.path.join(ROOT, "config", "slam_node.yaml")))
    node_config["queue_size"] = args.queue_size
    # The bags' odometry (tf from rosbag play) can trail their scans on a
    # loaded machine by more than a live robot's 0.2 s.
    node_config["transform_timeout_s"] = max(node_config["transform_timeout_s"], 1.0)
    args.node_config = os.path.join(out, "slam_node.yaml")
    with open(args.node_config, "w") as f:
        yaml.safe_dump(node_config, f)
    if args.domain_id < 0:
        args.domain_id = random.SystemRandom().randint(1, 200)
    if args.tamper and not args.netns:
        sys.exit("flock_masters: --tamper needs --netns (the switch tampers)")
    names = ["robot%d" % (k + 1) for k in range(args.agents)]
    if args.secure or args.intruder:
        make_keys(args, out, names)
    args.peer_addresses = ["10.77.0.%d" % (k + 1) for k in range(args.agents)] if args.netns else ["127.0.0.1"]
    strangers = intruders(args, out) if args.intruder else []
    hosts = args.agents + len(strangers)
    robots = [Robot("robot%d" % (k + 1), k, args, bag, rendezvous, out) for k in range(args.agents)]
    for r in robots:  # a fresh run: no map saved by an earlier one to resume from
        shutil.rmtree(os.path.dirname(r.prefix), ignore_errors=True)
    kill_name, kill_at = None, None
    if args.kill:
        kill_name, _, at = args.kill.partition("@")
        kill_at = None if at == "exchange" else float(at)
        if kill_name not in [r.name for r in robots]:
            sys.exit("flock_masters: --kill names no robot of the bag")
    events = []
    watch = None
    switch = None
    if args.netns:
        if os.geteuid() != 0:
            sys.exit("flock_masters: --netns needs root (network namespaces)")
        teardown_netns(hosts)
        switch = setup_netns(hosts, args, out)
        time.sleep(0.5)
        if switch.poll() is not None:
            teardown_netns(hosts)
            sys.exit("flock_masters: the switch did not start")
    try:
        for r in robots:
            r.start_core()
        deadline = time.time() + 30
        while not all(r.master_up() for r in robots):
            if time.time() > deadline:
                sys.exit("flock_masters: the masters did not come up")
            time.sleep(0.3)
        for r in robots:  # before any node starts: the recorders too stamp with the bags' clock
            r.set_sim_time()
            r.start_record()
            r.start_robot()
        watch = victim = None
        trigger_stamp = []  # (wall, the victim's clock) when the kill fired
        if kill_name:
            victim = next(r for r in robots if r.name == kill_name)
        if kill_at is None and victim:
            watch_log = open(os.path.join(out, "kill_trigger.log"), "w")
            watch = subprocess.Popen(victim.wrap + ["rostopic", "echo", "-p", "/flock/rendezvous"],
                                     env=dict(victim.env, PYTHONUNBUFFERED="1"),
                                     stdout=subprocess.PIPE, stderr=watch_log, text=True)
            fired = threading.Event()

            def trigger():  # kills as the first rendezvous arrives: the exchange is under way
                watch.stdout.readline()  # the CSV header, printed with the first message
                line = watch.stdout.readline()
                if line:
                    victim.kill_robot()
                    received_ns = int(line.split(",")[0])  # %time: the victim's (simulated) clock
                    trigger_stamp.append((time.time(), received_ns * 1e-9))
                    fired.set()
            threading.Thread(target=trigger, daemon=True).start()
        wait_ready(robots, watch and victim, args.ready_timeout)
        for x in strangers:
            x.start()
        for r in robots:
            r.start_play()
        bag_start = read_bag_start(bag)
        anchor = (time.time() + 4.0, bag_start)  # (wall, bag time): the players wait 4 s (-d 4)
        killed = restarted_at = None
        print("flock_masters: %d robots, masters on ports %s, DDS domain %d; logs in %s" %
              (len(robots), " ".join(str(r.port) for r in robots), args.domain_id, out), file=sys.stderr)
        last_progress = 0.0
        while any(r.procs["play"].poll() is None for r in robots) or (restarted_at and time.time() < restarted_at):
            time.sleep(0.1)
            sim = anchor[1] + (time.time() - anchor[0]) * args.rate  # estimated until the kill fixes it
            if watch and not fired.is_set() and watch.poll() is not None:
                raise RuntimeError("the kill trigger (rostopic echo) ended without a rendezvous: see %s"
                                   % os.path.join(out, "kill_trigger.log"))
            due = fired.is_set() if watch else (kill_at is not None and sim >= kill_at)
            if victim and killed is None and due:
                if watch:
                    anchor = trigger_stamp[0]
                    killed, sim = anchor
                else:
                    victim.kill_robot()
                    killed = time.time()
                events.append({"event": "map file after the kill", "robot": kill_name,
                               **check_map_file(victim.prefix + ".tbm")})
                events.append({"event": "killed", "robot": kill_name, "bag_time": sim, "wall": killed})
                print("flock_masters: killed %s at bag time %.1f" % (kill_name, sim), file=sys.stderr)
            if killed and restarted_at is None and time.time() - killed >= args.restart_after:
                victim.start_robot()
                restarted_at = time.time()
                events.append({"event": "restarted", "robot": kill_name, "bag_time": sim, "wall": restarted_at})
                print("flock_masters: restarted %s at bag time %.1f" % (kill_name, sim), file=sys.stderr)
            if time.time() - last_progress > 10:
                last_progress = time.time()
                print("flock_masters: bag time %.1f" % sim, file=sys.stderr)
        time.sleep(args.linger)
    finally:
        if watch and watch.poll() is None:
            watch.kill()
        for x in strangers:  # first: what they received is theirs to write
            x.stop()
        # Recorders first, while every link still hears every peer; then the
        # robots (they save on exit), then the masters.
        for what in ["play", "record", "robot", "core"]:
            for r in robots:
                r.stop(what)
        if switch:
            switch.send_signal(signal.SIGTERM)
            switch.wait(timeout=10)
            teardown_netns(hosts)
    summary = {"bag": bag, "agents": args.agents, "seed": args.seed, "events": events,
               "robots": summarise(robots, out)}
    if args.netns and os.path.exists(os.path.join(out, "switch.json")):
        summary["switch"] = json.load(open(os.path.join(out, "switch.json")))
    for r in robots:  # saved on exit: whole
        summary["robots"][r.name]["map_file_at_exit"] = check_map_file(r.prefix + ".tbm")
    summary["secure"] = args.secure
    if strangers:
        summary.update(intruder_summary(strangers, summary["robots"]))
    json.dump(summary, open(os.path.join(out, "masters.json"), "w"), indent=1)
    for name, info in summary["robots"].items():
        merged = sorted({tuple(sorted((x["agent"], x["peer"]))) for x in info["reports"] if x["accepted"]})
        print("%s: %d poses, %d saves, reports seen %d (merged pairs %s), link %s" %
              (name, info["poses"], len(info["saves"]), len(info["reports"]),
               " ".join("%s+%s" % p for p in merged) or "none",
               json.dumps({k: v for k, v in (info["stats"] or {}).items() if k in ("sent", "received", "peers")})))
    exchanges = [x for x in summary["robots"]["robot1"]["reports"] if x["accepted"] and x["exchange_ms"] > 0]
    for x in sorted(exchanges, key=lambda x: x["stamp"]):
        print("exchange %s <- %s: %.0f ms, %.2f MB in, %.2f MB out" % (x["agent"], x["peer"], x["exchange_ms"],
                                                                     x["bytes_received"] / 1e6, x["bytes_sent"] / 1e6))
    if strangers:
        print("intruders: %s" % json.dumps({k: summary["intruder"][k] for k in
                                            ("received", "received_map_bytes", "accepted_by_robots")}))
        print("forger: %s" % json.dumps({k: v for k, v in summary["forger"].items() if k != "by_robot"}))
    failures = verdict(summary, rendezvous)
    for f in failures:
        print("flock_masters: FAILED: " + f)
    if "switch" in summary:
        sw = summary["switch"]
        print("switch: %d frames, %d dropped (%.1f %%), %d tampered, delay %.0f ms" %
              (sw["received"], sw["dropped"], 100.0 * sw["dropped"] / max(1, sw["received"]), sw.get("tampered", 0),
               sw["delay_ms"]))
    return 1 if args.check and failures else 0


def verdict(summary, rendezvous_file):
    """What went wrong: a scheduled pair not merged on both sides, a link that rejected or refused."""
    import yaml
    pairs = {tuple(sorted(e["robots"])) for e in yaml.safe_load(open(rendezvous_file))["events"]}
    merged = {(x["agent"], x["peer"]) for info in summary["robots"].values() for x in info["reports"] if x["accepted"]}
    out = ["%s never merged %s" % (a, b) for p in sorted(pairs) for a, b in [p, p[::-1]] if (a, b) not in merged
           and a in summary["robots"] and b in summary["robots"]]
    if "intruder" in summary:
        x, f = summary["intruder"], summary["forger"]
        if x["accepted_by_robots"] or f["accepted_by_robots"]:
            out.append("the robots accepted %d messages of the strangers and %d forged ones" %
                       (x["accepted_by_robots"], f["accepted_by_robots"]))
        if x["received"] or x["received_map_bytes"]:
            out.append("the strangers received %d envelopes, %d bytes of maps" % (x["received"], x["received_map_bytes"]))
        for name in summary["robots"]:
            n = f["rejected_sender"].get(name, 0)
            if not n:
                out.append("%s's link never refused the forger's envelopes" % name)
            elif n > f["forged"]:  # more than the forger forged: the link refused someone else too
                out.append("%s's link refused %d envelopes, the forger forged %d" % (name, n, f["forged"]))
    for name, info in summary["robots"].items():
        stats = info["stats"] or {}
        expected = {"rejected_sender"} if "forger" in summary else set()  # the forger's: refused, as they must be
        bad = {k: v for k, v in stats.items() if (k.startswith("rejected_") or k == "send_failures") and v
               and k not in expected}
        if bad:
            out.append("%s's link: %s" % (name, bad))
        if not info["map_file_at_exit"]["loads"]:
            out.append("%s's map file at exit: %s" % (name, info["map_file_at_exit"]["why"]))
    return out


KEYS = os.path.join(ROOT, "scripts", "flock_keys")
FORGER = "robot9"


def keys(*cmd):
    subprocess.run([sys.executable, KEYS] + list(cmd), check=True, stdout=subprocess.DEVNULL)


def make_keys(args, out, names):
    """--secure: a flock in OUT/keys with the robots enrolled (or --keys). --intruder: another flock's robot
    (OUT/keys_other), a robot enrolled and revoked before the start (its old folder in OUT/revoked_robot), and the
    forger, enrolled."""
    if args.keys and not args.secure:
        sys.exit("flock_masters: --keys is the flock folder of --secure: give both")
    if args.keys:
        args.keys = os.path.abspath(args.keys)
        missing = [n for n in names if not os.path.isdir(os.path.join(args.keys, "robots", n))]
        if missing:
            sys.exit("flock_masters: --keys %s has no folder for %s" % (args.keys, " ".join(missing)))
        if args.intruder:
            sys.exit("flock_masters: --intruder makes its own flock: leave out --keys")
        return
    args.keys = os.path.join(out, "keys")
    for d in ["keys", "keys_other", "revoked_robot"]:
        shutil.rmtree(os.path.join(out, d), ignore_errors=True)
    keys("init", args.keys, "--flock", "masters")
    for n in names + ([FORGER, "robot8"] if args.intruder else []):
        keys("add", args.keys, n)
    if args.intruder:
        shutil.copytree(os.path.join(args.keys, "robots", "robot8"), os.path.join(out, "revoked_robot"))
        keys("revoke", args.keys, "robot8")
        keys("init", os.path.join(out, "keys_other"), "--flock", "strangers")
        keys("add", os.path.join(out, "keys_other"), "intruder_ca")


def lossy_datagram(secure):
    """Datagram size behind the lossy switch: one frame each (1400), or with security the least that holds a DDS
    Security handshake message (8192: six frames)."""
    return 8192 if secure else 1400


class Stranger:
    """A flock_dds_intruder on the flock's domain (its own namespace with --netns)."""

    def __init__(self, name, index, security_dir, forger, args, out):
        self.name, self.forger, self.out = name, forger, out
        host = args.agents + index
        self.netns = "flr%d" % (host + 1) if args.netns else None
        address = "10.77.0.%d" % (host + 1) if args.netns else "127.0.0.1"
        exe = os.path.join(ROOT, ".ws", "devel", "lib", "flock_slam", "flock_dds_intruder")
        self.json = os.path.join(out, "intruder_%s.json" % name)
        self.cmd = (["ip", "netns", "exec", self.netns] if self.netns else []) + [
            exe, "--agent", name, "--address", address, "--peers", ",".join(args.peer_addresses), "--domain",
            str(args.domain_id), "--index", str(host), "--forge", "robot1", "--out", self.json,
            "--max-message-bytes", str(lossy_datagram(bool(security_dir)) if args.netns else 65500)] + (
            ["--security-dir", security_dir] if security_dir else []) + (["--forger"] if forger else [])
        self.proc = None

    def start(self):
        if os.path.exists(self.json):
            os.remove(self.json)
        self.proc = subprocess.Popen(self.cmd, stdout=subprocess.DEVNULL,
                                     stderr=open(os.path.join(self.out, "intruder_%s.log" % self.name), "w"))

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def report(self):
        try:
            return json.load(open(self.json))
        except (OSError, ValueError) as error:
            return {"error": "no report: %s" % error}


def intruders(args, out):
    """Three strangers and a forger (--intruder)."""
    return [Stranger("intruder", 0, "", False, args, out),
            Stranger("intruder_ca", 1, os.path.join(out, "keys_other", "robots", "intruder_ca"), False, args, out),
            Stranger("robot8", 2, os.path.join(out, "revoked_robot"), False, args, out),
            Stranger(FORGER, 3, os.path.join(args.keys, "robots", FORGER), True, args, out)]


def intruder_summary(strangers, robots):
    """What the strangers received and what of theirs the robots published on their masters (each injected
    message names its stranger: heartbeat agent, rendezvous source "intruder:NAME", merge report agent)."""
    def accepted(name, info):
        return (info["presence_from"].get(name, 0) * (name != FORGER) + info["rendezvous_sources"].get("intruder:" + name, 0)
                + sum(1 for x in info["reports"] if x["agent"] == name or x["reason"] == "intruder:" + name))
    by = {}
    for x in strangers:
        report = x.report()
        report["accepted_by_robot"] = {r: accepted(x.name, info) for r, info in robots.items()}
        by[x.name] = report
    others = [x.name for x in strangers if not x.forger]
    forger = by[FORGER]
    return {"intruder": {"received": sum(by[n].get("received", 0) for n in others),
                         "received_map_bytes": sum(by[n].get("received_map_bytes", 0) for n in others),
                         "accepted_by_robots": sum(sum(by[n]["accepted_by_robot"].values()) for n in others),
                         "by_stranger": {n: by[n] for n in others}},
            "forger": {"agent": FORGER, "sent": forger.get("sent", 0), "forged": forger.get("forged", 0),
                       "received": forger.get("received", 0),
                       "accepted_by_robots": sum(forger["accepted_by_robot"].values()),
                       "rejected_sender": {r: (info["stats"] or {}).get("rejected_sender", 0)
                                           for r, info in robots.items()},
                       "by_robot": forger["accepted_by_robot"]}}


def sh(*cmd):
    subprocess.run(list(cmd), check=True)


def setup_netns(agents, args, out):
    """flr1..flrN, each with a veth to namespace flsw, and the switch there."""
    sh("ip", "netns", "add", "flsw")
    sh("ip", "-n", "flsw", "link", "set", "lo", "up")
    for k in range(1, agents + 1):
        ns = "flr%d" % k
        sh("ip", "netns", "add", ns)
        sh("ip", "link", "add", "flv%d" % k, "type", "veth", "peer", "name", "flsw%d" % k)
        sh("ip", "link", "set", "flv%d" % k, "netns", ns)
        sh("ip", "link", "set", "flsw%d" % k, "netns", "flsw")
        sh("ip", "-n", ns, "addr", "add", "10.77.0.%d/24" % k, "dev", "flv%d" % k)
        sh("ip", "-n", ns, "link", "set", "lo", "up")
        sh("ip", "-n", ns, "link", "set", "flv%d" % k, "up")
        sh("ip", "-n", "flsw", "link", "set", "flsw%d" % k, "up", "promisc", "on")
        # Whole checksums on every frame: the switch forwards frames as they are.
        for name, where in [("flv%d" % k, ns), ("flsw%d" % k, "flsw")]:
            subprocess.run(["ip", "netns", "exec", where, "ethtool", "-K", name, "tx", "off"], capture_output=True)
    return subprocess.Popen(["ip", "netns", "exec", "flsw", os.path.join(ROOT, "scripts",
                                                                         "flock_netem_switch"),
                             "--ports"] + ["flsw%d" % k for k in range(1, agents + 1)] +
                            ["--delay-ms", str(args.delay_ms), "--loss", str(args.loss), "--seed", str(args.seed),
                             "--tamper", str(getattr(args, "tamper", 0.0)),
                             "--stats", os.path.join(out, "switch.json")])


def teardown_netns(agents):
    for ns in ["flsw"] + ["flr%d" % k for k in range(1, agents + 1)]:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def check_map_file(path):
    """What a .tbm file holds as far as its frame says: whole, and its CRC (map/map_file.h)."""
    try:
        data = open(path, "rb").read()
    except OSError as error:
        return {"loads": False, "why": str(error)}
    if len(data) < 40 or data[:8] != b"FLOCKTBM":
        return {"loads": False, "why": "not a map file"}
    stored = int.from_bytes(data[-4:], "little")
    whole = zlib.crc32(data[:-4]) == stored
    return {"loads": whole, "why": "" if whole else "checksum mismatch", "crc32": stored, "bytes": len(data)}


def read_bag_start(path):
    import rosbag
    with rosbag.Bag(path) as b:
        return b.get_start_time()


if __name__ == "__main__":
    sys.exit(main())
