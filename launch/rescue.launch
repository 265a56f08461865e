<?xml version="1.0"?>
<!-- The robot: a V4L2 camera through camera -> SLAM -> detector -> survivors, planner
     (-> recorder), with a static base_link -> camera transform, and rviz when asked.
     roslaunch rescue_vslam rescue.launch [device:=0] [camera_info:=my_camera.yaml]
         [model:=yolo11n.engine] [conf:=0.25] [mask:=obstacles.png] [rviz:=true]
     Another driver's images or a bag instead of camera_node:
     roslaunch rescue_vslam rescue.launch camera:=false image_topic:=/usb_cam/image_raw
         camera_info_topic:=/usb_cam/camera_info [compressed:=true] [use_sim_time:=true]
     Push it into a namespace per robot with <group ns="robot1"> or ROS_NAMESPACE=robot1:
     every topic name is relative. Outputs: out_dir, relative to $ROS_HOME (~/.ros) by
     default, where roslaunch runs the nodes. -->
<launch>
  <arg name="camera" default="true" doc="run camera_node (required: the launch ends with it); false = the images come from image_topic (another driver, rosbag play)"/>
  <arg name="image_topic" default="camera/image_raw" doc="the images every node takes (sensor_msgs/Image; camera_node publishes there when it runs)"/>
  <arg name="camera_info_topic" default="camera/camera_info" doc="their sensor_msgs/CameraInfo"/>
  <arg name="compressed" default="false" doc="with camera:=false: take sensor_msgs/CompressedImage on image_topic/compressed (image_transport's compressed), decoded by image_decompressor"/>
  <arg name="use_sim_time" default="false" doc="true: ROS time from /clock (rosbag play --clock)"/>
  <arg name="device" default="0" doc="V4L2 device index (/dev/videoN), or a video file / image folder"/>
  <arg name="camera_info" default="" doc="camera_info YAML of the camera (camera_calibration); SLAM needs it"/>
  <arg name="calibration" default="" doc="SLAM calibration file; empty = from camera/camera_info"/>
  <arg name="rate" default="0" doc="frames per second; 0 = the device's own"/>
  <arg name="max_frames" default="0" doc="camera_node stops after this many frames (0 = all)"/>
  <arg name="width" default="0" doc="requested capture width (0 = driver default)"/>
  <arg name="height" default="0" doc="requested capture height (0 = driver default)"/>
  <arg name="model" default="" doc="YOLO model: .pt, OpenVINO folder, .onnx or TensorRT .engine; empty = the project's default"/>
  <arg name="conf" default="0.25" doc="minimum detection confidence"/>
  <arg name="mask" default="" doc="obstacle mask image for the planner; empty = none (or publish planner/mask)"/>
  <arg name="resize_mask" default="false"/>
  <arg name="config" default="" doc="YAML overriding keys of config/rescue.yaml"/>
  <arg name="frame_id" default="camera_optical" doc="optical frame of the images"/>
  <arg name="map_frame" default="map" doc="SLAM's fixed frame (per robot, e.g. robot1/map, with several robots)"/>
  <arg name="base_frame" default="base_link" doc="robot base frame; empty = no static transform, SLAM publishes map -> camera"/>
  <arg name="mount" default="[0.0, 0.0, 0.3, -1.5707963, 0.0, -1.5707963]"
       doc="base_frame -> frame_id: x y z (m) roll pitch yaw (rad); default: forward-looking camera 0.3 m up"/>
  <arg name="odom_frame" default="" doc="REP-105: your wheel odometry's frame (it publishes odom -> base_frame); SLAM then publishes map -> odom instead of map -> base_frame"/>
  <arg name="camera_info_url" default="" doc="calibration URL (file:///... or package://...), wins over camera_info; camera/set_camera_info writes there"/>
  <arg name="camera_height" default="" doc="camera height above the floor in metres: SLAM's map, path and tf in metres (empty = map units)"/>
  <arg name="survivors" default="true" doc="run survivor_node (people on the map)"/>
  <arg name="slam" default="true"/>
  <arg name="detector" default="true" doc="false: run detector_node on another machine on the same master"/>
  <arg name="record" default="true"/>
  <arg name="out_dir" default="rescue_vslam/robot" doc="where the recorder writes a folder per run; relative = under $ROS_HOME (~/.ros)"/>
  <arg name="nice" default="10" doc="niceness of slam_node and recorder_node, so that the detector gets the CPU first (0 = equal)"/>
  <arg name="rviz" default="false"/>

  <param if="$(arg use_sim_time)" name="/use_sim_time" value="true"/>

  <!-- every node's camera/image_raw and camera/camera_info are the chosen topics (the
       decoder's output with compressed:=true) -->
  <arg name="decode" value="$(eval arg('compressed') and not arg('camera'))"/>
  <arg name="images_in" value="$(eval 'camera/image_decoded' if arg('decode') else arg('image_topic'))"/>
  <remap from="camera/image_raw" to="$(arg images_in)"/>
  <remap from="camera/camera_info" to="$(arg camera_info_topic)"/>

  <node if="$(arg decode)" pkg="rescue_vslam" type="image_decompressor" name="image_decompressor"
        output="screen">
    <remap from="in" to="$(arg image_topic)"/>
    <remap from="out" to="camera/image_decoded"/>
  </node>

  <node if="$(arg camera)" pkg="rescue_vslam" type="camera_node" name="camera_node" required="true" output="screen">
    <param name="source" value="$(arg device)" type="str"/>
    <param name="camera_info" value="$(arg camera_info)"/>
    <param name="camera_info_url" value="$(arg camera_info_url)"/>
    <param name="frame_id" value="$(arg frame_id)"/>
    <param name="rate" value="$(arg rate)" type="double"/>
    <param name="width" value="$(arg width)" type="int"/>
    <param name="height" value="$(arg height)" type="int"/>
    <param name="max_frames" value="$(arg max_frames)" type="int"/>
    <!-- the first frame once the detector (its model loaded), SLAM and the recorder take the
         images (at most wait_timeout, 30 s), so that a file or folder is recorded whole -->
    <rosparam param="wait_nodes" subst_value="true">$(eval str((['detector_node'] if arg('detector') else []) + (['slam_node'] if arg('slam') else []) + (['recorder_node'] if arg('record') else [])))</rosparam>
    <!-- the static base_frame -> camera transform (tf2 static broadcaster in camera_node) -->
    <param name="base_frame" value="$(arg base_frame)"/>
    <rosparam param="mount" subst_value="true">$(arg mount)</rosparam>
  </node>

  <node if="$(arg slam)" pkg="rescue_vslam" type="slam_node" name="slam_node" output="screen"
        launch-prefix="nice -n $(arg nice)">
    <param name="calibration" value="$(arg calibration)"/>
    <param if="$(eval arg('camera_height') != '')" name="camera_height_m" value="$(arg camera_height)" type="double"/>
    <param name="map_frame" value="$(arg map_frame)"/>
    <!-- map -> base_link (so that map -> base_link -> camera is the SLAM camera pose) -->
    <param name="published_frame" value="$(arg base_frame)"/>
    <!-- REP-105: with odom_frame set, map -> odom instead (odom -> base_link is the odometry's) -->
    <param name="odom_frame" value="$(arg odom_frame)"/>
  </node>

  <node if="$(arg detector)" pkg="rescue_vslam" type="detector_node" name="detector_node" output="screen">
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

  <include if="$(arg rviz)" file="$(find rescue_vslam)/launch/rviz.launch"/>
</launch>
