"""package.xml is complete (issue 17): its dependencies, resolved to Debian 12
packages as rosdep resolves them there, are exactly the Debian packages the
Makefile installs (DEPS), the toolchain aside; and every library CMake finds
is declared."""
import os
import re
import xml.etree.ElementTree as ET

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))

# rosdep key -> the Debian 12 packages it stands for (Debian's own ROS 1).
DEBIAN = {
    "catkin": {"catkin", "python3-catkin-pkg"},
    "message_generation": {"ros-message-generation", "python3-empy"},
    "message_runtime": {"ros-message-runtime"},
    "roscpp": {"libroscpp-dev"},
    "std_msgs": {"libstd-msgs-dev", "python3-std-msgs"},
    "std_srvs": {"libstd-srvs-dev"},
    "rosbag": {"librosbag-dev", "python3-rosbag"},
    "roslz4": {"libroslz4-dev"},
    "bzip2": {"libbz2-dev"},
    "sensor_msgs": {"libsensor-msgs-dev", "ros-sensor-msgs", "python3-sensor-msgs"},
    "nav_msgs": {"libnav-msgs-dev", "python3-nav-msgs"},
    "geometry_msgs": {"libgeometry-msgs-dev", "ros-geometry-msgs", "python3-geometry-msgs"},
    "tf2_msgs": {"libtf2-msgs-dev", "python3-tf2-msgs"},  # scripts/flock_online reads /tf_static
    "tf2_ros": {"libtf2-ros-dev"},
    "yaml-cpp": {"libyaml-cpp-dev"},
    "eigen": {"libeigen3-dev"},
    "libopencv-dev": {"libopencv-dev"},
    "fastrtps": {"libfastrtps-dev"},
    "fastcdr": {"libfastcdr-dev"},
    "nlohmann-json-dev": {"nlohmann-json3-dev"},
    "fastddsgen": {"fastddsgen"},
    "roscore": {"ros-core"},
    "roslaunch": {"python3-roslaunch"},
    "rospy": {"python3-rospy"},
    "rosnode": {"python3-rosnode"},
    "rosbash": {"rosbash"},
    "python3-numpy": {"python3-numpy"},
    "python3-matplotlib": {"python3-matplotlib"},
    "python3-yaml": {"python3-yaml"},
    "rostest": {"librostest-dev", "python3-rostest"},
    "gtest": {"googletest", "libgtest-dev"},
    "python3-pytest": {"python3-pytest"},
    "procps": {"procps"},
    "iproute2": {"iproute2"},
    "ethtool": {"ethtool"},
    "file": {"file"},
    "libssl-dev": {"libssl-dev"},
    "openssl": {"openssl"},
}
TOOLCHAIN = {"g++", "make", "cmake"}
# find_package() name -> the rosdep key that provides it.
CMAKE = {"catkin": "catkin", "rostest": "rostest", "yaml-cpp": "yaml-cpp", "Eigen3": "eigen",
         "nlohmann_json": "nlohmann-json-dev", "OpenCV": "libopencv-dev", "fastrtps": "fastrtps",
         "fastcdr": "fastcdr", "OpenSSL": "libssl-dev"}


def package_keys():
    root = ET.parse(os.path.join(ROOT, "package.xml")).getroot()
    tags = ("depend", "build_depend", "exec_depend", "test_depend", "buildtool_depend")
    return {e.text.strip() for tag in tags for e in root.iter(tag)}


def makefile_deps():
    text = open(os.path.join(ROOT, "Makefile")).read().replace("\\\n", " ")
    deps = set()
    for name in ("DEPS_BUILD", "DEPS_RUN", "DEPS_TEST"):
        deps |= set(re.search(r"^%s\s*:=(.*)$" % name, text, re.M).group(1).split())
    return deps


def test_every_key_is_known_and_installed():
    keys, deps = package_keys(), makefile_deps()
    unknown = keys - set(DEBIAN)
    assert not unknown, "package.xml keys without a Debian mapping here: %s" % sorted(unknown)
    missing = {k: sorted(DEBIAN[k] - deps) for k in keys if DEBIAN[k] - deps}
    assert not missing, "declared in package.xml, not installed by the Makefile: %s" % missing


def test_every_installed_package_is_declared():
    declared = set().union(*(DEBIAN[k] for k in package_keys() if k in DEBIAN))
    undeclared = makefile_deps() - declared - TOOLCHAIN
    assert not undeclared, "installed by the Makefile, missing from package.xml: %s" % sorted(undeclared)


def test_every_library_cmake_finds_is_declared():
    text = open(os.path.join(ROOT, "CMakeLists.txt")).read()
    found = set(re.findall(r"find_package\((\w[\w-]*)", text))
    assert found - set(CMAKE) == set(), "find_package without a mapping: %s" % sorted(found - set(CMAKE))
    keys = package_keys()
    assert {CMAKE[f] for f in found} <= keys, sorted({CMAKE[f] for f in found} - keys)
