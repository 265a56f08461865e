<?xml version="1.0"?>
<!-- The demo: a video file (default: the default video) or an image folder through
     camera -> SLAM -> detector -> survivors, planner -> recorder; records to out_dir (./rescue demo: out/demo/; the
     files of video mode, survivors.csv, trajectory_tum.txt) and ends when the video does (the
     camera node is required).
     roslaunch rescue_vslam demo.launch [video:=FILE|FOLDER] [camera_info:=YAML] [rviz:=true] -->
<launch>
  <!-- ./rescue exports RESCUE_VSLAM_VIDEO (the default video in .cache/data/); from an install
       space, or without it, give video:= -->
  <arg name="video" default="$(optenv RESCUE_VSLAM_VIDEO)"
       doc="video file or folder of images (sorted by name); default $RESCUE_VSLAM_VIDEO"/>
  <arg name="camera_info" default="$(find rescue_vslam)/config/camera_vtest.yaml"
       doc="camera_info YAML of the video's camera (camera_calibration format)"/>
  <arg name="calibration" default="" doc="SLAM calibration (KITTI calib.txt or camera_info YAML); empty = from camera/camera_info"/>
  <arg name="rate" default="0" doc="frames per second; 0 = the file's own"/>
  <!-- ./rescue demo plays the rescue scenario: video, camera_info, calibration, rate and
       camera_height from .cache/scenario -->
  <arg name="camera_height" default="" doc="camera height above the floor in metres (a metric SLAM map, DESIGN §6); empty = none"/>
  <arg name="max_frames" default="0" doc="stop after this many frames (0 = all)"/>
  <arg name="loop" default="false"/>
  <arg name="model" default="" doc="YOLO model (.pt, OpenVINO folder, .onnx, TensorRT .engine); empty = the project's default"/>
  <arg name="conf" default="0.25" doc="minimum detection confidence"/>
  <arg name="mask" default="" doc="obstacle mask image (non-zero = obstacle); empty = none"/>
  <arg name="resize_mask" default="false"/>
  <arg name="config" default="" doc="YAML overriding keys of config/rescue.yaml"/>
  <arg name="out_dir" default="rescue_vslam/demo" doc="where the recorder writes a folder per run; relative = under $ROS_HOME (~/.ros); ./rescue demo: out/demo"/>
  <arg name="survivors" default="true" doc="run survivor_node (people on the map)"/>
  <arg name="slam" default="true" doc="run slam_node"/>
  <arg name="record" default="true" doc="run recorder_node"/>
  <arg name="frame_id" default="camera_optical"/>
  <arg name="nice" default="10" doc="niceness of slam_node and recorder_node, so that the detector gets the CPU first (0 = equal)"/>
  <arg name="rviz" default="false"/>
  <arg name="rviz_config" default="$(find rescue_vslam)/rviz/rescue.rviz"/>

  <node pkg="rescue_vslam" type="camera_node" name="camera_node" required="true" output="screen">
    <param name="source" value="$(arg video)"/>
    <param name="camera_info" value="$(arg camera_info)"/>
    <param name="frame_id" value="$(arg frame_id)"/>
    <param name="rate" value="$(arg rate)" type="double"/>
    <param name="max_frames" value="$(arg max_frames)" type="int"/>
    <param name="loop" value="$(arg loop)"/>
    <!-- start once the detector, the recorder and SLAM take the images (each subscribes when
         ready: the detector once its model is loaded) -->
    <rosparam param="wait_nodes" subst_value="true">$(eval str(['detector_node'] + (['slam_node'] if arg('slam') else []) + (['recorder_node'] if arg('record') else [])))</rosparam>
  </node>

  <node if="$(arg slam)" pkg="rescue_vslam" type="slam_node" name="slam_node" output="screen"
        launch-prefix="nice -n $(arg nice)">
    <param name="calibration" value="$(arg calibration)"/>
    <param if="$(eval arg('camera_height') != '')" name="camera_height_m"
           value="$(arg camera_height)" type="double"/>
  </node>

  <node pkg="rescue_vslam" type="detector_node" name="detector_node" output="screen">
    <param name="model_path" value="$(arg model)"/>
    <param name="min_conf" value="$(arg conf)" type="double"/>
    <param name="config" value="$(arg config)"/>
  </node>

  <node pkg="rescue_vslam" type="planner_node" name="planner_node" output="screen">
    <param name="mask" value="$(arg mask)"/>
    <param name="resize_mask" value="$(arg resize_mask)"/>
    <param name="config" value="$(arg config)"/>
  </node>

  <node if="$(eval arg('survivors') and arg('slam'))" pkg="rescue_vslam" type="survivor_node" name="survivor_node" output="screen">
    <param name="calibration" value="$(arg calibration)"/>
  </node>

  <node if="$(arg record)" pkg="rescue_vslam" type="recorder_node" name="recorder_node" output="screen"
        launch-prefix="nice -n $(arg nice)">
    <param name="out_dir" value="$(arg out_dir)"/>
    <param name="config" value="$(arg config)"/>
  </node>

  <include if="$(arg rviz)" file="$(find rescue_vslam)/launch/rviz.launch">
    <arg name="config" value="$(arg rviz_config)"/>
  </include>
</launch>
