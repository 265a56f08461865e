std_msgs/Header header
# INITIALISING, TRACKING or LOST
string state
uint32 tracked_points
uint32 keyframes
uint32 map_points
uint32 loop_closures
