# Every survivor confirmed so far (by id); header: frame map, stamp = the latest image placed.
std_msgs/Header header
Survivor[] survivors
