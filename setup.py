# catkin_python_setup(): installs flock_slam_tools (src/flock_slam_tools) with the package.
from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(packages=["flock_slam_tools"], package_dir={"": "src"}))
