# Used by catkin_python_setup() only: do not run it by hand (see README: ./rescue setup).
# Two Python packages: the ROS-free library and the ROS layer the nodes import.
from setuptools import find_packages, setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(
    packages=find_packages("src"),
    package_dir={"": "src"},
    package_data={"rescue_vslam.slam": ["data/*"]},
))
