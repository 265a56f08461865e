"""Planning on the image: sectors, the occupancy grid from a mask, A* and the Dijkstra cost
field, the recommendation score, and the OccupancyGrid data of those grids."""
