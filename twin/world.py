"""One PyBullet world shared by the sim robot, the sim radio and the sim clock.

The world owns simulated time. :meth:`PyBulletWorld.advance` runs fixed physics steps (the Thymio's
100 Hz motor tick, ``assets/thymio/twin.toml``) and calls each actor's ``before_step`` / ``after_step``
around every step; the foundation's :class:`~opencsi.rig.WorldClock` calls it from ``sleep``. When every
actor is at rest (motors stopped, body still), time jumps forward without physics steps: a survey that
records for seconds at each stop costs no simulation.
"""

from __future__ import annotations

import logging
import math
import tomllib
from pathlib import Path
from typing import Any, Protocol

from opencsi.config import Config
from opencsi.paths import asset
from opencsi.twin.floor import Floor

log = logging.getLogger(__name__)

TWIN_PARAMS = asset("thymio/twin.toml")


def load_twin_params(path: Path = TWIN_PARAMS) -> dict[str, Any]:
    """The twin's parameter table (``assets/thymio/twin.toml``) as nested dicts."""
    with open(path, "rb") as f:
        return tomllib.load(f)


def _direct_client(BulletClient):
    """A headless BulletClient. ``BulletClient(DIRECT)`` passes ``options=''``, which makes pybullet
    print "argv[0]=" on stdout for every world; connecting without options prints nothing."""
    import os

    import pybullet

    client = BulletClient.__new__(BulletClient)
    client._shapes, client._pid = {}, os.getpid()  # what BulletClient.__init__ sets (pybullet_utils)
    client._client = pybullet.connect(pybullet.DIRECT)
    return client


class Actor(Protocol):
    """Something that lives in the world and acts around each physics step."""

    def before_step(self) -> None: ...

    def after_step(self) -> None: ...

    def at_rest(self) -> bool: ...


class PyBulletWorld:
    """A headless PyBullet world: a flat floor with the tape layout as texture, and its actors.

    Args:
        floor: the rendered tape layout (its raster is also what the ground sensors see).
        seed: master seed of everything random in the world (actors seed their generators from it).
        params: the twin's parameter table (default: ``assets/thymio/twin.toml``).
        texture: put the floor's raster on the floor as a texture (for camera images; costs a PNG write).
        gui: connect PyBullet's GUI (a window: needs a display) instead of the headless engine.
    """

    def __init__(
        self,
        floor: Floor,
        seed: int = 0,
        params: dict[str, Any] | None = None,
        texture: bool = False,
        gui: bool = False,
    ) -> None:
        import pybullet
        from pybullet_utils.bullet_client import BulletClient

        self.floor = floor
        self.params = params if params is not None else load_twin_params()
        self.seed = int(seed)
        self.time_step_s = float(self.params["physics"]["time_step_s"])
        self.p = BulletClient(connection_mode=pybullet.GUI) if gui else _direct_client(BulletClient)
        self.p.setGravity(0, 0, -float(self.params["physics"]["gravity_m_s2"]))
        self.p.setTimeStep(self.time_step_s)
        self.p.setPhysicsEngineParameter(numSolverIterations=int(self.params["physics"]["solver_iterations"]))
        plane = self.p.createCollisionShape(pybullet.GEOM_PLANE)
        self.plane_id = self.p.createMultiBody(0, plane)
        self.p.changeDynamics(
            self.plane_id, -1, lateralFriction=float(self.params["physics"]["floor_friction"])
        )
        self.texture_path: Path | None = None
        if texture:
            self.add_floor_texture()
        self.actors: list[Actor] = []
        self._step = self.p.stepSimulation
        self._step_us = int(round(self.time_step_s * 1e6))
        self._now_us = 0
        self._physics_us = 0
        self.physics_steps = 0
        self._closed = False

    @classmethod
    def from_config(cls, config: Config) -> PyBulletWorld:
        return cls(Floor.from_config(config.floor), seed=config.seed)

    # ------------------------------------------------------------------------------------------ time

    @property
    def now_s(self) -> float:
        """Simulated time in seconds since the world was made (kept as integer microseconds)."""
        return self._now_us / 1e6

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds of simulated time pass (physics steps only while something moves).

        Time is counted in whole microseconds, so that the same sequence of ``advance`` calls gives the
        same sequence of physics steps in every run (what makes a resumed survey equal an uninterrupted
        one). While every actor is at rest, whole steps are skipped: the actors keep no clock of their own
        beyond the steps they ran, so idle time changes nothing in the simulation.
        """
        if dt_s < 0 or not math.isfinite(dt_s):
            raise ValueError(f"dt_s must be a finite number >= 0, got {dt_s!r}")
        self._now_us = now_us = self._now_us + int(round(dt_s * 1e6))
        step_us, physics_us, actors, step = self._step_us, self._physics_us, self.actors, self._step
        steps = 0
        # (this runs once per physics step: names bound once, one actor without the generic loops)
        try:
            if len(actors) == 1:
                (a,) = actors
                at_rest, before, after = a.at_rest, a.before_step, a.after_step
                while physics_us + step_us <= now_us:
                    if at_rest():
                        physics_us += (now_us - physics_us) // step_us * step_us
                        break
                    before()
                    step()
                    steps += 1
                    physics_us += step_us
                    after()
            else:
                while physics_us + step_us <= now_us:
                    if all(a.at_rest() for a in actors):
                        physics_us += (now_us - physics_us) // step_us * step_us
                        break
                    for a in actors:
                        a.before_step()
                    step()
                    steps += 1
                    physics_us += step_us
                    for a in actors:
                        a.after_step()
        finally:
            self._physics_us = physics_us
            self.physics_steps += steps

    # ---------------------------------------------------------------------------------------- floor

    def add_floor_texture(self, max_px: int = 4096) -> Path:
        """Lay the floor raster on the floor as a texture (a thin textured quad over the raster's extent).

        The PNG goes to a temporary folder (PyBullet loads textures from files); returns its path.
        """
        import tempfile

        import cv2

        out = Path(tempfile.mkdtemp(prefix="opencsi-floor-")) / "floor.png"
        self.floor.write_texture(out, max_px=max_px)
        w_m, h_m = self.floor.size_m
        x0 = self.floor.origin_m[0] - 0.5 * self.floor.resolution_m
        y0 = self.floor.origin_m[1] - 0.5 * self.floor.resolution_m
        z = 0.0002
        verts = [[x0, y0, z], [x0 + w_m, y0, z], [x0 + w_m, y0 + h_m, z], [x0, y0 + h_m, z]]
        # texture rows: the PNG's top row is the raster's last row (largest y)
        uvs = [[0, 0], [1, 0], [1, 1], [0, 1]]
        vis = self.p.createVisualShape(
            self.p.GEOM_MESH, vertices=verts, indices=[0, 1, 2, 0, 2, 3], uvs=uvs, normals=[[0, 0, 1]] * 4
        )
        self.floor_visual_id = self.p.createMultiBody(0, -1, vis)
        tex = self.p.loadTexture(str(out))
        self.p.changeVisualShape(self.floor_visual_id, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        self.texture_path = out
        del cv2
        return out

    def top_view(self, center_m: tuple[float, float], width_m: float, px: int = 128):
        """An orthographic-ish camera image from above: ``[px, px, 3]`` uint8 RGB (TinyRenderer)."""
        import numpy as np

        height_m = 2.0
        fov = math.degrees(2 * math.atan(width_m / 2 / height_m))
        view = self.p.computeViewMatrix(
            [center_m[0], center_m[1], height_m], [center_m[0], center_m[1], 0], [0, 1, 0]
        )
        proj = self.p.computeProjectionMatrixFOV(fov, 1.0, 0.5, 3.0)
        _, _, rgba, _, _ = self.p.getCameraImage(px, px, view, proj, renderer=self.p.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(px, px, 4)[:, :, :3]

    def close(self) -> None:
        """Disconnect PyBullet. Safe twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self.p.disconnect()
        except Exception as exc:  # already gone
            log.debug("pybullet disconnect: %s", exc)
