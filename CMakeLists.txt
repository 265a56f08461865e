cmake_minimum_required(VERSION 3.0.2)
project(rescue_vslam)

# ./rescue is the developer entry point at the repository root (sets up the machine and the
# workspace); it is not part of the installed package.
#catkin_lint: ignore uninstalled_script

find_package(catkin REQUIRED COMPONENTS geometry_msgs message_generation std_msgs)

catkin_python_setup()

add_message_files(
  FILES
  Detection.msg
  DetectionArray.msg
  Recommendation.msg
  RecommendationArray.msg
  SlamStatus.msg
  Survivor.msg
  SurvivorArray.msg
)
generate_messages(DEPENDENCIES geometry_msgs std_msgs)

# rep105: dynamic_reconfigure of planner_node (the weights, start_px) and detector_node
# (min_conf); the .cfg files live in config/ (the package's fixed top-level folders), their
# ranges are checked against src/rescue_vslam/params/schema.py by test/test_reconfigure.py
find_package(dynamic_reconfigure REQUIRED)
generate_dynamic_reconfigure_options(config/Planner.cfg config/Detector.cfg)

catkin_package(CATKIN_DEPENDS dynamic_reconfigure geometry_msgs message_runtime std_msgs)

catkin_install_python(
  PROGRAMS
  scripts/rescue_cli
  scripts/camera_node
  scripts/slam_node
  scripts/detector_node
  scripts/planner_node
  scripts/recorder_node
  scripts/survivor_node
  scripts/image_decompressor
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)

# ./rescue's workspace links each top-level folder of the checkout into .ws/src/rescue_vslam,
# and install(DIRECTORY) copies a link as a link (an install space pointing into the source
# tree): the folders' files are installed one by one, as real files (globbed at cmake time).
foreach(share_dir config launch rviz)
  file(GLOB share_files ${share_dir}/*)
  install(FILES ${share_files} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/${share_dir})
endforeach()

# The default detector model (the COCO YOLO11n OpenVINO INT8 export, 3.3 MB) that ./rescue
# setup puts in .models/, so that the install space detects without model:=; without it the
# detector's FATAL names model:= (rescue_vslam.detection.detector.default_model_path).
file(GLOB model_files .models/yolo11n_int8_openvino_model/*)
if(model_files)
  install(FILES ${model_files}
    DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/models/yolo11n_int8_openvino_model
  )
else()
  message(STATUS "${PROJECT_NAME}: no .models/yolo11n_int8_openvino_model: no default model installed")
endif()

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/ros/camera.test)
  add_rostest(test/ros/camera_faults.test)
  add_rostest(test/ros/bus.test)
  add_rostest(test/ros/hz_video.test)
  add_rostest(test/ros/slam_hz.test)
  add_rostest(test/ros/slam_kitti.test)
  add_rostest(test/ros/pause.test)
  add_rostest(test/ros/bad_params.test)
  add_rostest(test/ros/demo_csv.test)
  add_rostest(test/ros/survivors.test)
  add_rostest(test/ros/slam_new_map.test)
  add_rostest(test/ros/stop_on_sigint.test)
  add_rostest(test/ros/recorder.test)
  add_rostest(test/ros/vision.test)
  add_rostest(test/ros/bag_play.test)
  # rep105: REP-105 tf, services, diagnostics, dynamic_reconfigure, camera_info_url
  add_rostest(test/ros/rep105.test)
  add_rostest(test/ros/reconfigure.test)
  add_rostest(test/ros/camera_info_url.test)
endif()
