"""Offscreen MP4 of a run (``ifpc sim ... --video``), with the CoM, the ZMP and the ground reaction force drawn in.

Rendering uses MuJoCo's offscreen renderer (``MUJOCO_GL=egl`` by default, set by
``ifpc.sim`` before MuJoCo is imported; CPU-only machines render through Mesa's
llvmpipe, the Debian packages libegl1, libegl-mesa0 and libgl1-mesa-dri;
``osmesa`` also works where installed) and the MP4 (H.264) is encoded by the
``imageio-ffmpeg`` package (its bundled ffmpeg).  Both are checked before
anything is simulated: :func:`check_video` raises :class:`VideoUnavailable` with
one line saying what is missing.

The robot is drawn with its model's geoms (an MJCF's own; a URDF's visual meshes when the world was
built with ``WorldOptions(visual_meshes=True)``, what a video asks for) and, for the links left without
any geom, capsules between their joints (:func:`ifpc.sim.world.build_world`), semi-transparent under a
brightened headlight.  The camera follows the CoM from a distance that frames a robot twice the CoM's initial height.

Every frame shows, on top of the robot (:data:`LEGEND`):

* the whole-body CoM (yellow sphere) and its vertical projection on the floor (thin yellow line);
* the measured ZMP (red disc on the floor) and the desired one (green disc);
* the measured ground reaction force (red arrow from the measured ZMP, 0.5 m for the robot's weight).
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from ifpc.conventions import G0

__all__ = ["VideoUnavailable", "check_video", "VideoRecorder", "LEGEND"]

#: what the overlay draws, for reports
LEGEND = ("yellow sphere: CoM, with its vertical projection; red disc: measured ZMP; green disc: desired ZMP; "
          "red arrow: measured ground reaction force at the ZMP (0.5 m = the robot's weight)")

_COM_RGBA = np.array([1.0, 0.85, 0.0, 1.0], np.float32)
_COM_LINE_RGBA = np.array([1.0, 0.85, 0.0, 0.6], np.float32)
_ZMP_RGBA = np.array([0.9, 0.1, 0.1, 1.0], np.float32)
_ZMP_REF_RGBA = np.array([0.1, 0.75, 0.2, 0.9], np.float32)
_FORCE_RGBA = np.array([0.9, 0.1, 0.1, 0.9], np.float32)
_FORCE_LENGTH = 0.5  # m of arrow for a force equal to the robot's weight
_HEADLIGHT_AMBIENT = 0.35  # MuJoCo's default 0.1 leaves dark meshes (Talos's legs) nearly black
_HEADLIGHT_DIFFUSE = 0.55
_FRAME_MARGIN = 1.25  # visible half-height over the CoM's height (a robot spans about twice its CoM height)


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


def _add(scene: mujoco.MjvScene, kind, size, pos, rgba, mat=None):
    """One decoration geom appended to the scene (None when the scene is full)."""
    if scene.ngeom >= scene.maxgeom:
        return None
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, int(kind), np.asarray(size, float), np.asarray(pos, float),
                        (np.eye(3) if mat is None else np.asarray(mat, float)).reshape(9), rgba)
    g.category = int(mujoco.mjtCatBit.mjCAT_DECOR)
    scene.ngeom += 1
    return g


def _connector(scene: mujoco.MjvScene, kind, width, a, b, rgba) -> None:
    g = _add(scene, kind, np.zeros(3), np.zeros(3), rgba)
    if g is not None:
        mujoco.mjv_connector(g, int(kind), float(width), np.asarray(a, float), np.asarray(b, float))


def draw_overlay(scene: mujoco.MjvScene, com, zmp=None, force=None, zmp_ref=None, weight: float = 1.0) -> None:
    """Append the CoM, ZMP (measured, desired) and ground-force markers to a rendered scene (world = S).

    com (3,); zmp, zmp_ref (3,) points on the floor (or None / NaN: not drawn); force (3,) the ground
    reaction force on the robot, drawn from the measured ZMP; weight: the robot's m g (N), for the arrow scale.
    """
    com = np.asarray(com, float)
    floor = 0.001  # just above the floor plane, so that the discs are not z-fighting with it
    _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, [0.04, 0, 0], com, _COM_RGBA)
    _connector(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.005, com, [com[0], com[1], floor], _COM_LINE_RGBA)
    _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.015, 0.004, 0], [com[0], com[1], floor], _COM_RGBA)
    if zmp_ref is not None and np.all(np.isfinite(zmp_ref)):
        _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.035, 0.003, 0], [zmp_ref[0], zmp_ref[1], floor], _ZMP_REF_RGBA)
    if zmp is not None and np.all(np.isfinite(zmp)):
        p = np.array([zmp[0], zmp[1], floor + 0.003])
        _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, [0.025, 0.004, 0], p, _ZMP_RGBA)
        if force is not None and np.all(np.isfinite(force)) and np.linalg.norm(force) > 1e-6 * weight:
            # MuJoCo (4.0) draws an mjGEOM_ARROW of size[2] = L (what mjv_connector sets) L / 2 long: ask for twice
            tip = p + 2.0 * _FORCE_LENGTH * np.asarray(force, float) / weight
            _connector(scene, mujoco.mjtGeom.mjGEOM_ARROW, 0.02, p, tip, _FORCE_RGBA)


def _framing_distance(model: mujoco.MjModel, com_height: float) -> float:
    """Camera distance at which the view's half-height is ``_FRAME_MARGIN`` times the CoM's height."""
    return _FRAME_MARGIN * com_height / np.tan(np.radians(model.vis.global_.fovy) / 2)


def _brighten_headlight(scene: mujoco.MjvScene) -> None:
    """Raise the ambient and diffuse light of the scene's headlight."""
    for light in scene.lights[:scene.nlight]:
        if light.headlight:
            light.ambient[:] = _HEADLIGHT_AMBIENT
            light.diffuse[:] = _HEADLIGHT_DIFFUSE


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
        self.cam.distance = _framing_distance(world.model, float(world.data.subtree_com[world.root_body][2]))
        self.opt = mujoco.MjvOption()
        self.opt.flags[mujoco.mjtVisFlag.mjVIS_TRANSPARENT] = 1  # see the CoM and the force through the robot
        self.weight = float(world.mass) * G0
        self.next_t = 0.0
        self.frames = 0

    def maybe_capture(self, t: float, sample=None, zmp_ref=None) -> None:
        """Render a frame if one is due at run time t; with the tick's ``Sample`` (ifpc.sim.harness) the
        overlay shows its CoM, ZMP and contact force, and ``zmp_ref`` (x, y relative to RF) the desired ZMP."""
        if t + 1e-9 < self.next_t:
            return
        self.writer.send(np.ascontiguousarray(self.frame(sample, zmp_ref)))
        self.frames += 1
        self.next_t += 1.0 / self.fps

    def frame(self, sample=None, zmp_ref=None) -> np.ndarray:
        """The current state rendered (height x width x 3 RGB), with the overlay of ``sample`` (see maybe_capture)."""
        d = self.world.data
        self.cam.lookat[:] = d.subtree_com[self.world.root_body]
        self.renderer.update_scene(d, self.cam, scene_option=self.opt)
        _brighten_headlight(self.renderer.scene)
        if sample is not None:
            rf = np.asarray(sample.rf, float)
            zmp = None if not np.all(np.isfinite(sample.zmp)) else rf + np.array([sample.zmp[0], sample.zmp[1], 0.0])
            zr = None
            if zmp_ref is not None and np.all(np.isfinite(zmp_ref)):
                zr = rf + np.array([zmp_ref[0], zmp_ref[1], 0.0])
            draw_overlay(self.renderer.scene, sample.state.com, zmp, sample.wrench[:3], zr, self.weight)
        return self.renderer.render()

    def close(self) -> None:
        try:
            self.writer.close()
        finally:
            self.renderer.close()
