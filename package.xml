<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rescue_vslam</name>
  <version>0.1.0</version>
  <description>
    Camera-only rescue robot perception: monocular ORB visual SLAM, YOLO11n person detection,
    sector mapping, A* planning on an occupancy grid and target recommendation, as a ROS-free
    Python library with thin rospy nodes, launch files and an rviz configuration.
  </description>
  <maintainer email="rescue-vslam@example.org">rescue_vslam developers</maintainer>
  <license>AGPL-3.0-only</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</buildtool_depend>

  <build_depend>geometry_msgs</build_depend>
  <build_depend>message_generation</build_depend>
  <build_depend>std_msgs</build_depend>
  <build_depend>dynamic_reconfigure</build_depend>
  <build_export_depend>geometry_msgs</build_export_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <build_export_depend>std_msgs</build_export_depend>
  <build_export_depend>dynamic_reconfigure</build_export_depend>

  <exec_depend>message_runtime</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>message_filters</exec_depend>
  <!-- optional at run time (detections/vision; the nodes run without it): not in Debian 12,
       where ./rescue setup builds ../shared/third_party/vision_msgs in the workspace -->
  <exec_depend>vision_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>diagnostic_updater</exec_depend>
  <exec_depend>dynamic_reconfigure</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Not rosdep keys, on purpose (pip steps in the README, docs/interfaces.md "Install
       space"): ultralytics and ultralytics-thop (pip install with no-deps: their own lists pull
       pip OpenCV and a torch that replace a Jetson's), openvino, gtsam's Python wheels, and
       torch/torchvision (Debian's, or NVIDIA's JetPack wheels on a Jetson). -->

  <test_depend>rostest</test_depend>
  <test_depend>rosbag</test_depend>
  <test_depend>roslaunch</test_depend>
  <test_depend>rosnode</test_depend>
  <test_depend>rosgraph_msgs</test_depend>
  <test_depend>python3-psutil</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
</package>
