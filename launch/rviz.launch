<?xml version="1.0"?>
<!-- rviz alone with rviz/rescue.rviz, e.g. on a laptop watching the robot:
       export ROS_MASTER_URI=http://ROBOT_IP:11311 ROS_IP=LAPTOP_IP
       roslaunch rescue_vslam rviz.launch
     (the robot exports ROS_IP=ROBOT_IP before roslaunch rescue.launch). The displays use
     relative topic names: for a robot in a namespace, run ROS_NAMESPACE=robot1 roslaunch ... -->
<launch>
  <arg name="config" default="$(find rescue_vslam)/rviz/rescue.rviz"/>
  <node pkg="rviz" type="rviz" name="rviz" args="-d $(arg config)" output="log"/>
</launch>
