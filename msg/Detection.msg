# One detected object in image pixels (origin top-left).
string label
int32 class_id
float32 confidence
float32 x1
float32 y1
float32 x2
float32 y2
float32 cx
float32 cy
# 3x3 sector label, A1 (top-left) .. C3 (bottom-right)
string sector
# cell of the 30x30 navigation grid holding the centroid
int32 nav_row
int32 nav_col
