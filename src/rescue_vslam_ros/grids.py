"""The image-plane navigation grid as ROS messages: OccupancyGrid, Path and markers laid out in
a plane in front of the camera (see :mod:`rescue_vslam.planning.gridmaps`)."""

from typing import Optional, Sequence

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
from nav_msgs.msg import MapMetaData, OccupancyGrid, Path
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from rescue_vslam.planning import gridmaps

class GridGeometry(object):
    """Where the navigation grid is drawn: a plane ``depth`` m in front of the camera in the
    image's (optical) frame, ``resolution`` m per cell, centred on the optical axis."""

    def __init__(self, rows: int, cols: int, resolution: float, depth: float, frame_id: str = ""):
        self.rows, self.cols = rows, cols
        self.resolution, self.depth = resolution, depth
        self.frame_id = frame_id

    def header(self, image_header: Header) -> Header:
        return Header(stamp=image_header.stamp, frame_id=self.frame_id or image_header.frame_id)

    def point(self, row: float, col: float, lift: float = 0.0) -> Point:
        x, y = gridmaps.cell_position(row, col, self.rows, self.cols, self.resolution)
        return Point(x=x, y=y, z=self.depth - lift)

    def grid_msg(self, image_header: Header, data: np.ndarray, behind: float = 0.0) -> OccupancyGrid:
        """The grid ``behind`` metres beyond the plane (so two grids do not z-fight in rviz)."""
        x0, y0 = gridmaps.grid_origin(self.rows, self.cols, self.resolution)
        msg = OccupancyGrid(header=self.header(image_header))
        msg.info = MapMetaData(map_load_time=image_header.stamp, resolution=self.resolution,
                               width=self.cols, height=self.rows,
                               origin=Pose(position=Point(x=x0, y=y0, z=self.depth + behind),
                                           orientation=Quaternion(w=1.0)))
        msg.data = np.asarray(data, dtype=np.int8).tolist()
        return msg

    def path_msg(self, image_header: Header, cells: Optional[Sequence]) -> Path:
        header = self.header(image_header)
        msg = Path(header=header)
        for row, col in cells or []:
            msg.poses.append(PoseStamped(header=header, pose=Pose(
                position=self.point(row, col, lift=0.01), orientation=Quaternion(w=1.0))))
        return msg

    def markers_msg(self, image_header: Header, plan, ns: str = "persons") -> MarkerArray:
        """A DELETEALL (clears the last frame's), then one text marker per person of the
        FramePlan, by rank: '#rank sector score' (id = the detection's index)."""
        header = self.header(image_header)
        out = MarkerArray()
        out.markers.append(Marker(header=header, ns=ns, action=Marker.DELETEALL))
        for person in plan.ranked:
            row, col = person.cell
            target = person.rank == 1
            text = "#%d %s %.2f%s" % (person.rank, person.sector, person.score,
                                      "" if person.reachable else " unreachable")
            out.markers.append(Marker(
                header=header, ns=ns, id=person.index, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD,
                pose=Pose(position=self.point(row, col, lift=0.05), orientation=Quaternion(w=1.0)),
                scale=Point(x=0.0, y=0.0, z=1.6 * self.resolution), text=text,
                color=ColorRGBA(r=0.9 if target else 0.1, g=0.0 if target else 0.1,
                                b=0.0 if target else 0.5, a=1.0)))
        return out

