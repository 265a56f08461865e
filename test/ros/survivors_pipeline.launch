<?xml version="1.0"?>
<!-- The nodes survivors.test runs on a clip of the rescue scenario (started by its test node,
     on the test's master): camera -> SLAM (metric) + detector -> survivor_node -> recorder.
     No planner and no video: only what the survivors need. -->
<launch>
  <arg name="images"/>
  <arg name="camera_info"/>
  <arg name="camera_height"/>
  <arg name="out_dir"/>
  <arg name="rate" default="4.0"/>
  <node pkg="rescue_vslam" type="camera_node" name="camera_node" required="true" output="screen">
    <param name="source" value="$(arg images)"/>
    <param name="camera_info" value="$(arg camera_info)"/>
    <param name="rate" value="$(arg rate)" type="double"/>
    <param name="end_delay" value="3.0"/>
    <rosparam param="wait_nodes">[detector_node, slam_node, recorder_node]</rosparam>
  </node>
  <node pkg="rescue_vslam" type="slam_node" name="slam_node" output="screen">
    <param name="camera_height_m" value="$(arg camera_height)" type="double"/>
    <param name="cloud_every" value="3"/>
  </node>
  <node pkg="rescue_vslam" type="detector_node" name="detector_node" output="screen">
    <param name="overlay" value="false"/>
  </node>
  <node pkg="rescue_vslam" type="survivor_node" name="survivor_node" output="screen"/>
  <node pkg="rescue_vslam" type="recorder_node" name="recorder_node" output="screen">
    <param name="out_dir" value="$(arg out_dir)"/>
    <param name="write_video" value="false"/>
    <param name="save_every_s" value="1.0"/>
  </node>
</launch>
