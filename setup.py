# Used by catkin_python_setup() only: do not run it by hand (see README: ./rescue setup).
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(
    packages=["rescue_vslam", "rescue_vslam.slam"],
    package_dir={"": "src"},
    package_data={"rescue_vslam.slam": ["data/*"]},
))
