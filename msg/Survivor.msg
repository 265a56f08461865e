# One survivor: a real person placed in the map at their foot point and tracked across frames
# (docs/interfaces.md §6). A person keeps their id for the whole run.
# 1, 2, ... in the order the tracks were confirmed
uint32 id
# the last estimated foot point, in the SurvivorArray's header frame (map; metres when metric)
geometry_msgs/Point position
# stamps of the first and the last image the person was seen in
time first_seen
time last_seen
# images the person was placed in
uint32 frames_seen
float32 best_confidence
# the position changed by more than 1 m over the track (beyond its noise)
bool moving
