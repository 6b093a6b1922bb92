# flock_slam: one Makefile for a fresh Debian 12 machine.
#   make demo   - install, build, run the main job on the shipped data (out/demo/)
#   make test   - install, build, run every test (GoogleTest, rostest, pytest)
# Other targets: deps, build, test-arm64, bench, bench-pi, bench-speed, bench-robust, bench-live, bags, bench-odom, bench-slam, bench-filter, bench-relpose,
#   bench-flock-sim, bench-flock-online, bench-flock-masters, bench-experiments, soak, fuzz, fuzz-corpus,
#   screenshot, clean.

SHELL := /bin/bash
# Debian's ROS lives in /usr: its python3 must come first, not another one on PATH.
export PATH := /usr/bin:/bin:/usr/sbin:/sbin:$(PATH)
export ROS_IP := 127.0.0.1
export ROS_MASTER_URI ?= http://127.0.0.1:11311

WS := $(CURDIR)/.ws
BUILD_TYPE ?= Release
JOBS ?= 2

# Every Debian package the project needs, to build, run and test.
DEPS_BUILD := g++ make cmake catkin python3-catkin-pkg python3-empy \
  libroscpp-dev librosbag-dev libsensor-msgs-dev libnav-msgs-dev libgeometry-msgs-dev \
  libtf2-msgs-dev libtf2-ros-dev libstd-msgs-dev libstd-srvs-dev ros-message-generation ros-message-runtime \
  ros-sensor-msgs ros-geometry-msgs \
  libyaml-cpp-dev libeigen3-dev nlohmann-json3-dev libopencv-dev libfastrtps-dev libfastcdr-dev fastddsgen libbz2-dev libroslz4-dev libssl-dev
DEPS_RUN := python3-numpy python3-matplotlib python3-yaml python3-rosbag \
  python3-std-msgs python3-geometry-msgs python3-sensor-msgs python3-nav-msgs python3-tf2-msgs \
  python3-roslaunch python3-rospy python3-rosnode ros-core rosbash openssl
DEPS_TEST := googletest libgtest-dev librostest-dev python3-rostest python3-pytest procps iproute2 ethtool file
DEPS := $(DEPS_BUILD) $(DEPS_RUN) $(DEPS_TEST)

.PHONY: deps build test demo bench bench-pi bench-speed bench-robust bench-live bags bench-odom bench-slam bench-filter bench-relpose bench-flock-sim bench-flock-online bench-experiments \
  bench-flock-masters soak fuzz fuzz-corpus screenshot clean test-arm64

deps:
	@scripts/install_deps.sh $(DEPS)

build:
	@mkdir -p $(WS)/src
	@ln -sfn ../.. $(WS)/src/flock_slam
	cd $(WS) && catkin_make -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) -DPYTHON_EXECUTABLE=/usr/bin/python3 -j$(JOBS) \
	  | grep -vE '^(-- |\[ *[0-9]+%\] (Built|Linking|Building)|make\[[0-9]+\]: (Entering|Leaving))' ; exit $${PIPESTATUS[0]}

test: deps build
	@scripts/run_tests.sh

# The ROS-free core and its unit tests cross-built for aarch64 (Debian's
# cross toolchain, arm64 multiarch libraries) and run under qemu-user (~5 min).
test-arm64:
	@scripts/test_arm64.sh

demo: deps build
	@scripts/demo.sh

# Regenerates the simulated bags in bags/ bit for bit from bags/scenarios/.
bags: build
	@scripts/make_bags.sh

# Every benchmark (~2.5 h on 2 cores), then the generated part of
# docs/benchmarks.md and its plots (docs/bench/) are regenerated; progress a
# line per step. One seed: make bench BENCH_SEEDS=1. Some steps:
# scripts/bench_all filter pi_budget (steps listed in scripts/bench_all).
bench: build
	@scripts/install_deps.sh valgrind
	@BENCH_SEEDS="$(or $(BENCH_SEEDS),1 2 3 4 5)" scripts/bench_all

# Speed against accuracy: the thesis's step (config/thesis_step.yaml) against the default
# (callgrind instructions, per-scan CPU, relations error; seeds 1-5, ~25 min).
bench-speed: build
	@BENCH_SEEDS="$(or $(BENCH_SEEDS),1 2 3 4 5)" scripts/bench_all speed

# The Raspberry Pi budget alone (callgrind; ~30 min) into docs/benchmarks.md.
bench-pi: build
	@scripts/install_deps.sh valgrind
	@scripts/bench_all pi_budget

# The robustness benchmark (issue 15): the four Freiburg logs x seeds x
# perturbations of the log as it is read, and the filter preset; mean, worst
# seed and failure rate per cell; and the simulated worlds (~50 min for seeds 1-10 on 2 cores).
bench-robust: build
	@scripts/bench_robust --seeds "$(or $(BENCH_SEEDS),1 2 3 4 5 6 7 8 9 10)"

# Freiburg logs replayed live through flock_slam_node against flock offline
# (intel at 4x and 1x, mit-csail at 2x; ~60 min).
bench-live: build
	@scripts/bench_live

# The odometry-only figures of docs/benchmarks.md.
bench-odom: build
	@scripts/bench_odometry.sh

# Single-agent SLAM on the Freiburg logs: TBM vs Bayes, 5 seeds (long: ~30 min here).
bench-slam: build
	@scripts/bench_slam.sh

# The correlation filter's cost per 1040-beam scan, alone (fast-robot preset).
bench-filter: build
	@./flock bench_filter --bag bags/sim_single.bag --config config/filter_fast.yaml
	@./flock bench_corridor

# The flock's relative pose (>= 200 cases, Freiburg + simulator), conflict
# detection and merge cost, 5 seeds (~12 min; SLAM runs cached in out/bench/).
bench-relpose: build
	@./flock bench_relpose --seeds "1 2 3 4 5" --cache out/bench/relpose_cache --out out/bench/relpose

# The flock on the simulated two- and three-robot bags: ATE vs single agent, map vs world.
bench-flock-sim: build
	@scripts/bench_flock_sim.sh

# The thesis's experiments 1 and 2 on the four Freiburg logs, 5 seeds (~40 min).
bench-experiments: build
	@for log in aces intel fr079 mit-csail; do for e in 1 2; do \
	  ./flock experiment $$e --dataset $$log --out out/bench/experiment$$e/$$log; rc=$$?; \
	  [ $$rc -eq 0 -o $$rc -eq 3 ] || exit 1; done; done

# The flock online: flock_replay.launch on the simulated bags at 1x (~10 min; a
# four-robot bag is simulated into out/ from bench/sim_four.yaml; sim_places:
# two robots that never meet, merged by place recognition),
# every merge report against ground truth, CPU and memory per agent.
bench-flock-online: build
	@./flock online --bag bags/sim_three.bag --agents 3 --out out/bench/flock_online/sim_three
	@./flock online --bag bags/sim_two.bag --agents 2 --out out/bench/flock_online/sim_two
	@mkdir -p out/sim_four && ./flock sim --scenario bench/sim_four.yaml --out out/sim_four/sim_four
	@./flock online --bag out/sim_four/sim_four.bag --agents 4 --out out/bench/flock_online/sim_four
	@./flock online --bag bags/sim_places.bag --agents 2 --places --out out/bench/flock_online/sim_places

# The masterless flock: three robots, three masters, DDS on loopback, robot2
# killed mid-exchange and restarted from its saved map (~2 min; the same run
# is a test in make test).
bench-flock-masters: build
	@./flock masters --bag bags/sim_three.bag --agents 3 --kill robot2@exchange --out out/bench/flock_masters

# Faults at length: the loopback flock with robot2 killed mid-exchange, the
# flock in network namespaces (50 ms, 10 % loss) with robot3 killed
# mid-exchange, place recognition over that switch, the secure flock with strangers, and the exchange time against
# map size: security off with 1400-byte datagrams at 50 ms / 10 %, off and on
# with 8192 at 20 ms / 2 % (root; ~12 min).
soak: build
	@./flock masters --bag bags/sim_three.bag --agents 3 --kill robot2@exchange --check --out out/soak/loopback
	@./flock masters --bag bags/sim_three.bag --agents 3 --netns --kill robot3@exchange --check --out out/soak/netns
	@./flock masters --bag bags/sim_places.bag --agents 2 --netns --places --out out/soak/netns_places
	@./flock masters --bag bags/sim_three.bag --agents 3 --secure --intruder --check --out out/soak/secure
	@./flock dds_bench --security off --max-message-bytes 1400 --out out/soak/dds_exchange
	@./flock dds_bench --delay-ms 20 --loss 0.02 --out out/soak/dds_security

# The map-decoder fuzz target (libFuzzer, ASan + UBSan) for FUZZ_SECONDS
# (default 600); installs clang. The corpus test runs in make test.
fuzz: build
	@scripts/install_deps.sh clang
	@scripts/fuzz.sh

# Rewrites the fuzz target's seeds in test/corpus/map_decoder/.
fuzz-corpus: build
	@./flock fuzz_corpus test/corpus/map_decoder

# rviz under Xvfb while a bag plays: docs/rviz.png, and the three-robot flock
# in docs/flock_rviz.png (installs rviz, xvfb, imagemagick).
screenshot: build
	@scripts/install_deps.sh rviz xvfb imagemagick
	@scripts/rviz_screenshot.sh docs/rviz.png
	@scripts/rviz_screenshot.sh docs/flock_rviz.png 84 flock

clean:
	rm -rf $(WS) out
