"""flock_slam's Python tools as one package: trajectory evaluation (TUM and
ground-truth readers, the ATE and relations metrics), map images (PGM
readers, agreement of a map with its simulated world), the bench tables,
the masterless flock driver and the rviz config fitter. The executables in
scripts/ (flock_eval, flock_masters, flock_rviz, ...) are thin entry points;
catkin_python_setup() installs the package for an installed workspace."""
import os

# The source tree this package sits in (configs, bags, scripts), when it does.
SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
