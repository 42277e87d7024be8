"""The pinhole model of a fixed camera: world points (metres) to image pixels and back.

This is the geometry a calibrated real camera has (intrinsics from the field of view, square
pixels, no distortion; extrinsics from its pose). For a MuJoCo camera it is exactly what the
renderer draws, so the pixel a tracker finds in a rendered frame can be checked against the
projection of the true position (`tests/tasks/test_tracker.py`), and a pixel region can be
related to the table in metres (the goal regions of the roll tasks).

Pixel convention (OpenCV's): u grows to the right, v grows downwards, the centre of the
top-left pixel is (0, 0), so the image centre is ((width - 1) / 2, (height - 1) / 2). The
camera looks along its -z axis, x to the image's right and y to its top (MuJoCo's camera
frame); MuJoCo's `fovy` is the vertical field of view, so the focal length in pixels is
f = (height / 2) / tan(fovy / 2) for both axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from icpi.errors import InputError


@dataclass(frozen=True)
class PinholeCamera:
    """A fixed pinhole camera: image size (pixels), vertical field of view (degrees), pose."""

    width: int
    height: int
    fovy: float  #: vertical field of view, degrees
    position: np.ndarray  #: camera centre, world frame, m
    #: columns: the camera's x (image right), y (image up) and z (backwards) axes, world frame
    rotation: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float).reshape(3))
        object.__setattr__(self, "rotation", np.asarray(self.rotation, dtype=float).reshape(3, 3))

    @classmethod
    def from_model(
        cls, model: mujoco.MjModel, camera: str, width: int, height: int
    ) -> PinholeCamera:
        """The camera named `camera` of `model` (its pose at the model's reference
        configuration: a camera fixed in the world, as the roll tasks' cameras are)."""
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise InputError(f"the model has no camera named {camera!r}")
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        return cls(
            width=int(width),
            height=int(height),
            fovy=float(model.cam_fovy[cid]),
            position=data.cam_xpos[cid].copy(),
            rotation=data.cam_xmat[cid].reshape(3, 3).copy(),
        )

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height), pixels."""
        return self.width, self.height

    @property
    def focal(self) -> float:
        """Focal length, pixels."""
        return (self.height / 2) / np.tan(np.deg2rad(self.fovy) / 2)

    @property
    def principal_point(self) -> np.ndarray:
        """(u, v) of the optical axis, pixels."""
        return np.array([(self.width - 1) / 2, (self.height - 1) / 2])

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (u, v) of world points (..., 3) in metres; shape (..., 2)."""
        points = np.asarray(points, dtype=float)
        local = (points - self.position) @ self.rotation  # camera frame coordinates
        depth = -local[..., 2]
        if np.any(depth <= 0):
            raise InputError("a point lies behind the camera and has no pixel")
        uv = np.stack([local[..., 0] / depth, -local[..., 1] / depth], axis=-1)
        return self.principal_point + self.focal * uv

    def unproject(self, pixels: np.ndarray, plane_z: float) -> np.ndarray:
        """World points (..., 3), metres, on the horizontal plane z = `plane_z` seen at
        `pixels` (..., 2); the inverse of `project` for points on that plane."""
        pixels = np.asarray(pixels, dtype=float)
        uv = (pixels - self.principal_point) / self.focal
        rays_local = np.stack([uv[..., 0], -uv[..., 1], -np.ones(uv.shape[:-1])], axis=-1)
        rays = rays_local @ self.rotation.T
        if np.any(np.abs(rays[..., 2]) < 1e-12):
            raise InputError("a pixel's ray is parallel to the plane")
        scale = (plane_z - self.position[2]) / rays[..., 2]
        if np.any(scale <= 0):
            raise InputError(f"a pixel's ray does not meet the plane z = {plane_z} m")
        return self.position + scale[..., None] * rays

    def contains(self, pixels: np.ndarray) -> np.ndarray:
        """Whether each pixel (..., 2) lies inside the image."""
        pixels = np.asarray(pixels, dtype=float)
        return (
            (pixels[..., 0] >= -0.5)
            & (pixels[..., 0] <= self.width - 0.5)
            & (pixels[..., 1] >= -0.5)
            & (pixels[..., 1] <= self.height - 0.5)
        )
