# One ranked person. detection_index refers to DetectionArray.detections.
uint32 detection_index
uint32 rank
float64 score
bool reachable
# A* path cost in navigation cells (straight 1, diagonal sqrt 2); NaN when unreachable
float64 path_length
float64 pixel_distance
int32 target_row
int32 target_col
string sector
# The A* path as navigation cells (path_rows[i], path_cols[i]), the start cell first and the
# target cell last; both empty when unreachable
int32[] path_rows
int32[] path_cols
