"""The ROS layer of rescue_vslam: what the nodes in ``scripts/`` share. Translation only: every
algorithm lives in the ROS-free library ``rescue_vslam``; this package knows messages, the
library does not.

- :mod:`params` — node parameters (config/ros.yaml defaults, private ROS params, the library's
  keys), every bad value an InputError naming the parameter;
- :mod:`node` — node scaffolding: fatal errors, exit status 2 on bad input;
- :mod:`images` — sensor_msgs/Image <-> numpy (no cv_bridge);
- :mod:`conversions` — detections and recommendations <-> messages, and the planner's
  messages back to the library's FramePlan (what the recorder writes), and vision_msgs'
  Detection2DArray both ways;
- :mod:`vision` — vision_msgs, optional: its import, ``~input: vision``'s subscriptions;
- :mod:`grids` — the image-plane grids as OccupancyGrid, Path and markers;
- :mod:`stamps` — pairing messages of several topics by the image's stamp (message_filters);
- :mod:`pairing` — detections paired with the camera poses of ``slam/path``.
"""
