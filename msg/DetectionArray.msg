# Detections of one image; header = the image's header (stamp and frame_id).
std_msgs/Header header
uint32 image_width
uint32 image_height
Detection[] detections
