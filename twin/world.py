"""One PyBullet world shared by the sim robot, the sim radio and the sim clock.

The world owns simulated time. :meth:`PyBulletWorld.advance` runs fixed physics steps (the Thymio's
100 Hz motor tick, ``assets/thymio/twin.toml``) and calls each actor's ``before_step`` / ``after_step``
around every step; the foundation's :class:`~opencsi.parts.clock.WorldClock` calls it from ``sleep``. When
every actor is at rest (motors stopped, body still), time jumps forward without physics steps: a survey
that records for seconds at each stop costs no simulation.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import tempfile
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from opencsi.config import Config
from opencsi.core.paths import asset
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

    # heavy (pybullet, cv2): loaded when a world is built, not when the package is
    import pybullet

    client = BulletClient.__new__(BulletClient)
    client._shapes, client._pid = {}, os.getpid()  # what BulletClient.__init__ sets (pybullet_utils)
    client._client = pybullet.connect(pybullet.DIRECT)
    return client


#: idle headless clients with their floor plane, kept for the next world (:func:`reuse_clients`):
#: connecting and making the plane cost ~50 ms, more than stepping a short line takes
_POOL: list[tuple[tuple[float, ...], Any, int]] = []
_REUSE = 0


@contextlib.contextmanager
def reuse_clients(keep: int = 1) -> Iterator[None]:
    """Within the block, a headless world without a texture hands its PyBullet client back when it closes
    (every body but the floor plane removed) and the next such world takes it instead of connecting: a
    worker driving floor after floor connects once. Up to ``keep`` idle clients stay (after the block too,
    for the next one). The physics is the same: every world sets its engine parameters afresh, and a robot
    is loaded afresh at each placement anyway."""
    global _REUSE
    before, _REUSE = _REUSE, max(_REUSE, keep)
    try:
        yield
    finally:
        _REUSE = before


def release_clients() -> None:
    """Disconnect the idle clients :func:`reuse_clients` kept (a benchmark starts each run as a fresh
    process would)."""
    while _POOL:
        _, client, _ = _POOL.pop()
        if client._pid == os.getpid():
            try:
                client.disconnect()
            except Exception as exc:  # already gone
                log.debug("pybullet disconnect: %s", exc)


class Actor(Protocol):
    """Something that lives in the world and acts around each physics step.

    An actor alone in its world may also have ``run_steps(step, n) -> steps run``: the world's loop
    (``at_rest`` check, ``before_step``, ``step()``, ``after_step``, up to ``n`` times) run by the actor
    itself, which saves the world a call per hook on every step (the PyBullet Thymio has it).
    """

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
        # heavy (pybullet, cv2): loaded when a world is built, not when the package is
        import pybullet
        from pybullet_utils.bullet_client import BulletClient

        self.floor = floor
        self.params = params if params is not None else load_twin_params()
        self.seed = int(seed)
        self.time_step_s = float(self.params["physics"]["time_step_s"])
        phys = self.params["physics"]
        self._pool_key = tuple(
            float(phys[k]) for k in ("time_step_s", "gravity_m_s2", "solver_iterations", "floor_friction")
        )
        self._poolable = not gui and not texture
        pooled = self._take_pooled() if self._poolable and _REUSE else None
        if pooled is None:
            self.p = BulletClient(connection_mode=pybullet.GUI) if gui else _direct_client(BulletClient)
        else:
            self.p, self.plane_id = pooled
        self.p.setGravity(0, 0, -float(phys["gravity_m_s2"]))
        self.p.setTimeStep(self.time_step_s)
        self.p.setPhysicsEngineParameter(numSolverIterations=int(phys["solver_iterations"]))
        if pooled is None:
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
        #: simulated time in seconds since the world was made (``_now_us / 1e6``, kept beside it: read by
        #: every clock stamp of a loop step)
        self.now_s = 0.0
        self._physics_us = 0
        self.physics_steps = 0
        self._closed = False

    @classmethod
    def from_config(cls, config: Config) -> PyBulletWorld:
        return cls(Floor.from_config(config.floor), seed=config.seed)

    # ------------------------------------------------------------------------------------------ time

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
        self.now_s = now_us / 1e6
        step_us, physics_us, actors, step = self._step_us, self._physics_us, self.actors, self._step
        steps = 0
        # (this runs once per physics step: names bound once, one actor without the generic loops)
        try:
            run_steps = getattr(actors[0], "run_steps", None) if len(actors) == 1 else None
            if run_steps is not None and physics_us + step_us <= now_us:
                # one actor that runs its own steps (:meth:`ThymioBody.run_steps`): the loop below in it
                n = (now_us - physics_us) // step_us
                steps = run_steps(step, n)
                physics_us += n * step_us
            elif len(actors) == 1:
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

        # heavy (pybullet, cv2): loaded when a world is built, not when the package is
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
        height_m = 2.0
        fov = math.degrees(2 * math.atan(width_m / 2 / height_m))
        view = self.p.computeViewMatrix(
            [center_m[0], center_m[1], height_m], [center_m[0], center_m[1], 0], [0, 1, 0]
        )
        proj = self.p.computeProjectionMatrixFOV(fov, 1.0, 0.5, 3.0)
        _, _, rgba, _, _ = self.p.getCameraImage(px, px, view, proj, renderer=self.p.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(px, px, 4)[:, :, :3]

    def _take_pooled(self) -> tuple[Any, int] | None:
        for i, (key, client, plane_id) in enumerate(_POOL):
            if key == self._pool_key and client._pid == os.getpid():
                del _POOL[i]
                return client, plane_id
        return None

    def _give_back(self) -> bool:
        """Hand the client to the pool (:func:`reuse_clients`): every body but the plane removed."""
        if not (_REUSE and self._poolable and not self.texture_path and self.p._pid == os.getpid()):
            return False
        _POOL[:] = [e for e in _POOL if e[1]._pid == os.getpid()]  # a forked worker's copies are not its own
        if len(_POOL) >= _REUSE:
            return False
        p = self.p
        bodies = [p.getBodyUniqueId(i) for i in range(p.getNumBodies())]
        for b in bodies:
            if b != self.plane_id:
                p.removeBody(b)
        if p.getNumConstraints() or p.getNumBodies() != 1:
            return False  # something this world does not know of: not reused
        _POOL.append((self._pool_key, p, self.plane_id))
        return True

    def close(self) -> None:
        """Disconnect PyBullet (or, within :func:`reuse_clients`, hand the client on). Safe twice."""
        if self._closed:
            return
        self._closed = True
        for a in self.actors:
            if getattr(a, "body_id", None) is not None:
                a.body_id = None  # removed with the world (a pooled client keeps no robot)
        try:
            if self._give_back():
                return
        except Exception as exc:  # a client that cannot be cleaned is not reused
            log.debug("pybullet client not reused: %s", exc)
        try:
            self.p.disconnect()
        except Exception as exc:  # already gone
            log.debug("pybullet disconnect: %s", exc)
