"""Offscreen MP4 of a run (``ifpc sim ... --video``).

Rendering uses MuJoCo's offscreen renderer (``MUJOCO_GL=egl`` by default, set by
``ifpc.sim`` before MuJoCo is imported; ``osmesa`` also works where installed) and
the MP4 is encoded by the ``imageio-ffmpeg`` package (its bundled ffmpeg).  Both are
checked before anything is simulated: :func:`check_video` raises
:class:`VideoUnavailable` with one line saying what is missing.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

__all__ = ["VideoUnavailable", "check_video", "VideoRecorder"]


class VideoUnavailable(RuntimeError):
    """Offscreen rendering or MP4 encoding is not possible here (one line)."""


def _encoder():
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise VideoUnavailable("--video needs the imageio-ffmpeg package to encode MP4 "
                               "(pip install imageio-ffmpeg); nothing simulated") from None
    return imageio_ffmpeg


def check_video(model: mujoco.MjModel, width: int = 640, height: int = 480):
    """A working ``mujoco.Renderer`` and the MP4 encoder module, or :class:`VideoUnavailable`."""
    enc = _encoder()
    from ifpc import sim

    gl = sim.MUJOCO_GL_AT_IMPORT
    if gl is None:
        gl = "(unset when MuJoCo was imported)"
    try:
        renderer = mujoco.Renderer(model, height, width)
    except Exception as exc:  # noqa: BLE001 - any GL failure means: cannot render here
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise VideoUnavailable(f"--video: offscreen rendering is not available (MUJOCO_GL={gl}: {first}); "
                               "try MUJOCO_GL=egl or MUJOCO_GL=osmesa") from None
    return renderer, enc


class VideoRecorder:
    """Captures frames at ``fps`` from a side camera following the robot and writes an MP4."""

    def __init__(self, world, path, *, control_dt: float, fps: int = 25, width: int = 640, height: int = 480):
        self.world = world
        self.path = Path(path)
        self.fps = fps
        self.renderer, enc = check_video(world.model, width, height)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = enc.write_frames(str(self.path), (width, height), fps=fps, quality=7, macro_block_size=16,
                                       output_params=["-loglevel", "error"])
        self.writer.send(None)
        self.cam = mujoco.MjvCamera()
        self.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.cam.azimuth = 90.0 if world.planar else 135.0  # side view of the sagittal plane
        self.cam.elevation = -10.0
        self.cam.distance = 3.4 if world.planar else 3.6
        self.next_t = 0.0
        self.frames = 0

    def maybe_capture(self, t: float) -> None:
        if t + 1e-9 < self.next_t:
            return
        d = self.world.data
        com = d.subtree_com[self.world.root_body]
        self.cam.lookat[:] = (com[0], com[1], 0.75 * com[2])
        self.renderer.update_scene(d, self.cam)
        frame = self.renderer.render()
        self.writer.send(np.ascontiguousarray(frame))
        self.frames += 1
        self.next_t += 1.0 / self.fps

    def close(self) -> None:
        try:
            self.writer.close()
        finally:
            self.renderer.close()
