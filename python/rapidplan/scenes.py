"""Building the request parts: scenes (convex obstacles, depth images) and vehicle limits, as the
protobuf messages of rapidplan.v1 (which may also be built directly)."""

import os

import numpy as np

from rapidplan.v1 import planner_pb2 as pb


def _vec3(v):
    x, y, z = (float(c) for c in v)
    return pb.Vec3(x=x, y=y, z=z)


def sphere(center, radius, id=""):
    return pb.Obstacle(id=id, sphere=pb.Sphere(center=_vec3(center), radius=float(radius)))


def box(center, half_extents, orientation=None, id=""):
    """orientation: a unit quaternion (w, x, y, z), or None for axis-aligned."""
    b = pb.Box(center=_vec3(center), half_extents=_vec3(half_extents))
    if orientation is not None:
        w, x, y, z = (float(c) for c in orientation)
        b.orientation.CopyFrom(pb.Quaternion(w=w, x=x, y=y, z=z))
    return pb.Obstacle(id=id, box=b)


def cylinder(base_center, axis, radius, height, id=""):
    return pb.Obstacle(id=id, cylinder=pb.Cylinder(base_center=_vec3(base_center), axis=_vec3(axis),
                                                   radius=float(radius), height=float(height)))


def convex_scene(obstacles, bounds=None):
    """obstacles: Obstacle messages (sphere(), box(), cylinder()); bounds: (center, half_extents)
    of a room the vehicle must stay inside, or None."""
    scene = pb.ConvexScene(obstacles=list(obstacles))
    if bounds is not None:
        center, half_extents = bounds
        scene.bounds.CopyFrom(pb.Box(center=_vec3(center), half_extents=_vec3(half_extents)))
    return scene


def depth_scene(intrinsics, depth=None, png=None, depth_scale=0.001, min_range=0.0, max_range=0.0,
                fov_free_within=0.0, no_return_free=False):
    """A depth image as a DepthScene (trajectories and states then in the camera frame: z forward,
    x right, y down).

    intrinsics: (width, height, fx, fy, cx, cy). Give `depth`, an (height, width) array of metres
    (float32; 0, NaN and inf are no return), or `png`, a 16-bit grayscale PNG (a path or its bytes)
    in units of depth_scale metres, which the server decodes. Ranges of 0 are the server's
    defaults."""
    width, height, fx, fy, cx, cy = intrinsics
    image = pb.DepthImage(intrinsics=pb.CameraIntrinsics(width=int(width), height=int(height),
                                                         fx=float(fx), fy=float(fy), cx=float(cx),
                                                         cy=float(cy)))
    if (depth is None) == (png is None):
        raise ValueError("depth_scene: give depth (an array of metres) or png, not both")
    if depth is not None:
        array = np.ascontiguousarray(depth, dtype="<f4")
        if array.shape != (int(height), int(width)):
            raise ValueError("depth has shape %s; the intrinsics say (%d, %d)"
                             % (array.shape, height, width))
        image.encoding = pb.DEPTH_ENCODING_FLOAT32
        image.data = array.tobytes()
    else:
        if isinstance(png, (str, os.PathLike)):
            with open(png, "rb") as f:
                png = f.read()
        image.encoding = pb.DEPTH_ENCODING_PNG16
        image.data = bytes(png)
        image.depth_scale = float(depth_scale)
    return pb.DepthScene(image=image, min_range=float(min_range), max_range=float(max_range),
                         fov_free_within=float(fov_free_within),
                         no_return=pb.NO_RETURN_FREE_TO_MAX_RANGE if no_return_free
                         else pb.NO_RETURN_UNKNOWN)


def limits(thrust_min=5.0, thrust_max=30.0, body_rate_max=20.0, radius=0.0, min_section_time=0.002):
    """Vehicle limits (mass-normalised thrust in m/s^2, rad/s, m, s); the defaults are the
    server's kernels' defaults."""
    return pb.VehicleLimits(thrust_min=thrust_min, thrust_max=thrust_max,
                            body_rate_max=body_rate_max, radius=radius,
                            min_section_time=min_section_time)
