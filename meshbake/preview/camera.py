"""The preview camera: right-handed look-at, OpenGL perspective, default framing, default light.

Contract
- ``default_camera(center, radius, eye=None, target=None, up=None, fov=40.0) -> Camera``:
  without ``eye``/``target`` the camera frames the bounding sphere (center, radius)
  from a three-quarter view in front of +Z, slightly above and to the right;
  ``target`` defaults to the center, ``eye`` to the framing position.
- Up: ``up`` when given (refused when parallel to the view); otherwise +Y, or +Z
  when the view direction is within 10 degrees of the Y axis.
- ``Camera.view()`` looks down -Z in eye space (right-handed, OpenGL);
  ``Camera.projection(aspect)`` maps [near, far] to clip depth [-1, 1]; near and
  far bracket the bounding sphere (grown by ``margin``, e.g. for displacement).
- ``default_light(camera)`` -> unit direction from the surface toward the light:
  from the upper left, behind the viewer. ``unit(v, what)`` validates user vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from meshbake.core.errors import UsageError

UP_SWITCH_DEG = 10.0


def unit(v, what: str = "vector") -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(-1)
    n = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if v.shape != (3,) or not np.isfinite(v).all() or n < 1e-12:
        raise UsageError(f"{what} must be three finite numbers, not all zero, got {v.tolist()}")
    return v / n


@dataclass
class Camera:
    eye: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov: float  # vertical, degrees
    center: np.ndarray  # of the bounding sphere, for near/far
    radius: float

    @property
    def forward(self) -> np.ndarray:
        return unit(self.target - self.eye, "view direction")

    def basis(self):
        """(right, true up, back) unit vectors of the eye frame in world space."""
        back = -self.forward
        right = np.cross(self.up, back)
        right /= np.linalg.norm(right)
        return right, np.cross(back, right), back

    def view(self) -> np.ndarray:
        right, up, back = self.basis()
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = right, up, back
        m[:3, 3] = -m[:3, :3] @ self.eye
        return m

    def projection(self, aspect: float, margin: float = 0.0) -> np.ndarray:
        r = self.radius * 1.05 + margin
        d = float(np.dot(self.center - self.eye, self.forward))
        far = max(d + r, r * 1e-2)
        near = max(d - r, far * 1e-4)
        f = 1.0 / np.tan(np.radians(self.fov) / 2)
        m = np.zeros((4, 4))
        m[0, 0], m[1, 1] = f / aspect, f
        m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
        m[3, 2] = -1.0
        return m

    def mvp(self, aspect: float, margin: float = 0.0) -> np.ndarray:
        return self.projection(aspect, margin) @ self.view()


def pick_up(forward: np.ndarray, up=None) -> np.ndarray:
    if up is not None:
        up = unit(up, "--up")
        if abs(np.dot(up, forward)) > np.cos(np.radians(0.1)):
            raise UsageError("--up is parallel to the view direction; give another --up")
        return up
    y = np.array([0.0, 1.0, 0.0])
    if abs(np.dot(y, forward)) > np.cos(np.radians(UP_SWITCH_DEG)):
        return np.array([0.0, 0.0, 1.0])
    return y


def default_camera(center, radius, eye=None, target=None, up=None, fov=40.0) -> Camera:
    center = np.asarray(center, dtype=np.float64)
    if not (np.isfinite(fov) and 1.0 <= fov <= 170.0):
        raise UsageError(f"field of view must be 1 to 170 degrees, got {fov}")
    target = center if target is None else np.asarray(target, dtype=np.float64)
    if eye is None:
        direction = np.array([0.45, 0.35, 1.0]) / np.linalg.norm([0.45, 0.35, 1.0])
        # Fit the sphere in the narrower half-angle of a square frame, with a little room.
        dist = 1.1 * radius / np.sin(np.radians(fov) / 2) + np.linalg.norm(target - center)
        eye = target + dist * direction
    eye = np.asarray(eye, dtype=np.float64)
    if not (np.isfinite(eye).all() and np.isfinite(target).all()):
        raise UsageError("--eye and --target must be finite")
    if np.linalg.norm(target - eye) < 1e-12:
        raise UsageError("--eye and --target are the same point")
    forward = unit(target - eye, "view direction")
    return Camera(eye, target, pick_up(forward, up), float(fov), center, float(radius))


def default_light(camera: Camera) -> np.ndarray:
    right, up, back = camera.basis()
    return unit(-0.45 * right + 0.6 * up + 0.65 * back, "light")
