# Ranked recommendations, rank 1 first; header = the image's header.
std_msgs/Header header
Recommendation[] recommendations
