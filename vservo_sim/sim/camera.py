"""Offscreen MuJoCo camera: rendered RGB images, the camera pose in the vision frame, its intrinsics.

MuJoCo cameras look along their -z with y up; the vision frame (docs/design.md) has z forward, x right,
y down, so ``R_world_cv = cam_xmat @ diag(1, -1, -1)``. Intrinsics of a ``fovy`` camera follow
:meth:`vservo_sim.pinhole.intrinsics.Intrinsics.from_fovy` (pixel centres at integers).

Only :meth:`OffscreenCamera.rgb` is meant for feature extraction; :meth:`OffscreenCamera.depth` and
:meth:`OffscreenCamera.segmentation` are ground truth, for evaluation and tests.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

from ..errors import InputError
from ..pinhole.intrinsics import Intrinsics

__all__ = ["CameraSizeError", "OffscreenCamera", "R_MJ_CV", "RendererUnavailable", "render_bytes", "check_size"]

#: Rotation from the vision camera frame to MuJoCo's camera frame (and back: it is its own inverse).
R_MJ_CV = np.diag([1.0, -1.0, -1.0])


class RendererUnavailable(RuntimeError):
    """MuJoCo's offscreen renderer cannot start (no display and ``MUJOCO_GL`` not set to ``egl``)."""


class CameraSizeError(InputError):
    """The requested image is larger than the model's offscreen buffer (``<visual><global offwidth/offheight>``),
    or it and the buffer need more memory than the machine has free."""


#: Bytes a rendered period holds per image pixel: the renderer's RGB output and its copy, the grey image and
#: the vision's float work images (a rough upper figure, for refusing sizes that cannot fit).
IMAGE_BYTES_PER_PIXEL = 3 + 3 + 1 + 2 * 4
#: Bytes per pixel of the offscreen buffer, per multisample: RGBA colour and 24+8-bit depth-stencil.
BUFFER_BYTES_PER_SAMPLE = 4 + 4
#: The share of the free memory one camera may take.
MEMORY_SHARE = 0.5


def render_bytes(model: mujoco.MjModel, width: int, height: int) -> int:
    """The memory (bytes) rendering ``width`` x ``height`` images from ``model`` needs, about: the offscreen
    buffer (``offwidth`` x ``offheight``, ``offsamples`` samples a pixel, and its resolved copy) and the images
    of one period."""
    g = model.vis.global_, model.vis.quality
    offw, offh, samples = int(g[0].offwidth), int(g[0].offheight), max(1, int(g[1].offsamples))
    return offw * offh * BUFFER_BYTES_PER_SAMPLE * (samples + 1) + int(width) * int(height) * IMAGE_BYTES_PER_PIXEL


def _free_bytes() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_size(model: mujoco.MjModel, width: int, height: int) -> None:
    """Refuse, before anything is allocated, an image the offscreen buffer cannot hold or whose rendering
    needs more than :data:`MEMORY_SHARE` of the free memory (the message gives the estimate).

    Raises:
        CameraSizeError: naming the size, the buffer and the estimate.
    """
    if width <= 0 or height <= 0:
        raise CameraSizeError(f"image size must be positive, got {width}x{height}")
    offw, offh = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
    if width > offw or height > offh:
        raise CameraSizeError(
            f"image {width}x{height} exceeds the model's offscreen buffer {offw}x{offh}: "
            f'add <visual><global offwidth="{width}" offheight="{height}"/></visual> to the model'
        )
    need, free = render_bytes(model, width, height), _free_bytes()
    if free is not None and need > MEMORY_SHARE * free:
        raise CameraSizeError(
            f"image {width}x{height} with an offscreen buffer of {offw}x{offh} needs about {need / 2**30:.2f} GiB, "
            f"more than {MEMORY_SHARE:.0%} of the {free / 2**30:.2f} GiB free: use a smaller image or buffer"
        )


class OffscreenCamera:
    """A named (or numbered) MuJoCo camera rendered offscreen with :class:`mujoco.Renderer`.

    Args:
        model: the compiled model.
        camera: camera name or id.
        width, height: image size in pixels; at most the model's ``offwidth`` x ``offheight``.

    Raises:
        ValueError: unknown camera, or a camera without a ``fovy`` projection (``sensorsize`` cameras).
        CameraSizeError: the size exceeds the offscreen buffer, or needs more memory than is free
            (:func:`check_size`).
    """

    def __init__(self, model: mujoco.MjModel, camera: str | int, width: int = 640, height: int = 480) -> None:
        if isinstance(camera, str):
            cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                names = [model.camera(i).name for i in range(model.ncam)]
                raise ValueError(f"no camera named {camera!r} in the model (cameras: {names})")
        else:
            cam_id = int(camera)
            if not 0 <= cam_id < model.ncam:
                raise ValueError(f"camera id {cam_id} out of range: the model has {model.ncam} cameras")
        check_size(model, width, height)
        if np.any(model.cam_sensorsize[cam_id] > 0):
            raise ValueError(
                f"camera {camera!r} uses sensorsize/principalpixel; only fovy cameras are supported (docs/design.md)"
            )
        self._model = model
        self._cam_id = cam_id
        self._width, self._height = int(width), int(height)
        self._intrinsics = Intrinsics.from_fovy(float(model.cam_fovy[cam_id]), self._width, self._height)
        try:
            self._renderer: mujoco.Renderer | None = mujoco.Renderer(model, height=self._height, width=self._width)
        except Exception as exc:  # MuJoCo raises from its GL backends with messages about displays
            gl = os.environ.get("MUJOCO_GL", "unset")
            raise RendererUnavailable(
                f"MuJoCo cannot render offscreen with MUJOCO_GL={gl} ({exc}); without a display set MUJOCO_GL=egl "
                "before mujoco is imported (vservo_sim.app.process.configure() does)"
            ) from exc

    @property
    def camera_id(self) -> int:
        return self._cam_id

    @property
    def width(self) -> int:
        return self._width

    @property
    def height(self) -> int:
        return self._height

    @property
    def intrinsics(self) -> Intrinsics:
        """From ``fovy``: ``fx = fy = (H/2)/tan(fovy/2)``, ``cx = (W-1)/2``, ``cy = (H-1)/2``."""
        return self._intrinsics

    def wMc(self, data: mujoco.MjData) -> np.ndarray:
        """The camera pose in the world (4x4), camera axes in the vision convention (z forward, y down).

        Needs ``mj_forward`` (or a step) to have run on ``data``.
        """
        M = np.eye(4)
        M[:3, :3] = data.cam_xmat[self._cam_id].reshape(3, 3) @ R_MJ_CV
        M[:3, 3] = data.cam_xpos[self._cam_id]
        return M

    def _open_renderer(self) -> mujoco.Renderer:
        if self._renderer is None:
            raise RuntimeError("the camera has been closed")
        return self._renderer

    def _render(self, data: mujoco.MjData) -> np.ndarray:
        r = self._open_renderer()
        r.update_scene(data, camera=self._cam_id)
        return r.render()

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        """The rendered colour image, ``(H, W, 3)`` uint8: the only input of feature extraction."""
        return self._render(data).copy()

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """Ground truth only: metric depth z along the optical axis, ``(H, W)`` float (m)."""
        r = self._open_renderer()
        r.enable_depth_rendering()
        try:
            return np.asarray(self._render(data), dtype=float).copy()
        finally:
            r.disable_depth_rendering()

    def segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """Ground truth only: ``(H, W, 2)`` int of ``[object id, object type]``, ``-1`` for the background.

        Never to be used for feature extraction (the vision pipeline works on :meth:`rgb`).
        """
        r = self._open_renderer()
        r.enable_segmentation_rendering()
        try:
            return np.asarray(self._render(data)).copy()
        finally:
            r.disable_segmentation_rendering()

    def close(self) -> None:
        """Release the GL context (idempotent)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> OffscreenCamera:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
