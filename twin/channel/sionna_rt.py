"""Sionna RT as a second channel engine (``[channel] model = "sionna-rt"``; the optional extra ``sionna``).

The room is exported as a Mitsuba scene (one PLY per wall, floor, ceiling and obstacle, each with Sionna's
ITU-R P.2040 radio material of its name, :func:`opencsi.twin.channel.mesh.room_scene`) and ray-traced with
Sionna
RT's path solver: specular reflections up to ``max_depth``, and where asked diffuse reflection
(``scattering_coefficient`` > 0 on every material) and diffraction. Each Dot is a transmitter whose two
antennas have the room's port slants; the receive antenna has ``[channel] rx_polarization_deg``; both
isotropic, the Dot's own pattern (:func:`opencsi.twin.channel.paths.dot_pattern`) applied to every path by its
departure angle. The result is a :class:`opencsi.twin.channel.paths.Paths`, so the estimator layer above and
the
statistics are the image-source engine's.

On a machine without a GPU Sionna runs on the CPU through Dr.Jit's LLVM backend (Mitsuba variant
``llvm_ad_mono_polarized``), which needs the LLVM shared library, version 16 or newer for Dr.Jit 1.5
(with Debian's LLVM 15 the JIT aborts: ``Cannot select: fmaximum``): ``DRJIT_LIBLLVM_PATH`` names it, or
the newest ``libLLVM`` under the system's library folders is used (``.ci/system-deps`` installs Debian's
``libllvm19``).

Materials are reflecting half-spaces in the image-source engine; Sionna models a slab of a thickness, so
every material here gets ``thickness_m`` (10 m: inside a lossy slab that thick the wave dies out and the
slab reflects as the half-space does). Refraction is off: the image-source engine's obstacle losses are
TR 38.901's, not a slab's.

One call traces all its positions together, and the solver finds a few fewer paths per position the more
positions a call holds (:data:`opencsi.twin.channel.stats.BATCH`): a Sionna map depends slightly (about 1 %
in delay spread between 1 and 8 positions a call) on ``opencsi generate --chunk-locations``.

The path solver runs in Sionna's deterministic mode, so identical calls give bitwise identical responses
whatever Dr.Jit's thread count and schedule (why the default mode does not: ``SionnaRtModel.__init__``).
"""

from __future__ import annotations

import glob
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from opencsi.config import ChannelConfig
from opencsi.config.channels import SionnaRtParams
from opencsi.errors import DependencyNotInstalled
from opencsi.twin.channel.geometry import Room
from opencsi.twin.channel.mesh import room_scene
from opencsi.twin.channel.model import ChannelModel
from opencsi.twin.channel.paths import Paths, cfr, dot_pattern

VARIANT = "llvm_ad_mono_polarized"
_LLVM_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
    "/usr/lib/llvm-*/lib/libLLVM*.so*",
    "/usr/lib/*/libLLVM*.so*",
)


def _llvm_version(path: str) -> int:

    m = re.search(r"libLLVM[-.]?(?:so\.)?(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else 0


def find_libllvm() -> str | None:
    """``DRJIT_LIBLLVM_PATH`` or the newest system ``libLLVM`` (>= 16), None when there is none."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    found = sorted({p for g in _LLVM_GLOBS for p in glob.glob(g)}, key=_llvm_version)
    found = [p for p in found if _llvm_version(p) >= 16]
    return found[-1] if found else None


def import_sionna():
    """``(mitsuba, sionna.rt)`` on the CPU variant; a :class:`DependencyNotInstalled` or ``RuntimeError``
    saying what is missing."""
    lib = find_libllvm()
    if lib:
        if 0 < _llvm_version(lib) < 16:
            raise RuntimeError(
                f"Dr.Jit 1.5 needs LLVM >= 16, DRJIT_LIBLLVM_PATH is {lib} "
                "(Debian: apt-get install libllvm19)"
            )
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", lib)
    try:
        # optional (the sionna extra): loaded when the engine starts
        import mitsuba as mi
    except ImportError:
        raise DependencyNotInstalled(
            "the sionna-rt channel model needs Sionna RT: pip install 'opencsi-twin[sionna]'"
        ) from None
    if mi.variant() is None:
        try:
            mi.set_variant(VARIANT)
        except (ImportError, AttributeError) as exc:
            raise RuntimeError(
                f"Sionna RT on the CPU needs Dr.Jit's LLVM backend (variant {VARIANT}): {exc}; install an "
                "LLVM "
                "shared library >= 16 (Debian: apt-get install libllvm19) or set DRJIT_LIBLLVM_PATH"
            ) from None
    # optional (the sionna extra): loaded when the engine starts
    import sionna.rt as rt

    return mi, rt


PROBE = """
import numpy as np
from opencsi.twin.channel.sionna_rt import import_sionna
mi, rt = import_sionna()
scene = rt.load_scene()
scene.tx_array = scene.rx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
scene.add(rt.Transmitter("tx", position=mi.Point3f(0.0, 0.0, 3.0)))
scene.add(rt.Receiver("rx", position=mi.Point3f(1.0, 0.0, 0.0)))
paths = rt.PathSolver()(scene, max_depth=0)
assert np.array(paths.a[0]).size == 1
"""


def probe(timeout_s: float = 120.0) -> str | None:
    """Whether Sionna RT can trace on this machine, tried in a child process (the LLVM JIT aborts its
    process on an unsupported library): None when it can, else the reason with the child's last error."""

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))  # this process's imports
    try:
        r = subprocess.run(
            [sys.executable, "-c", PROBE],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            env=env,
        )
    except subprocess.TimeoutExpired:
        return f"a one-path trace did not finish in {timeout_s:.0f} s"
    if r.returncode == 0:
        return None
    lines = [
        ln for ln in (r.stderr or r.stdout).strip().splitlines() if ln.strip() and not ln.startswith(" ")
    ]
    return f"exit {r.returncode}: {lines[-1] if lines else '(no output)'}"


def scene_xml(room: Room, folder: Path, thickness_m: float, scattering_coefficient: float) -> Path:
    """Write ``room`` as a Mitsuba scene for Sionna RT into ``folder``; return the XML file."""
    mats, shapes = {}, []
    for i, (_name, material, mesh) in enumerate(room_scene(room)):
        fn = folder / f"shape{i}.ply"
        mesh.export(str(fn))
        mats.setdefault(material, f"mat-{material}")
        shapes.append(
            f'<shape type="ply" id="shape{i}"><string name="filename" value="{fn}"/>'
            f'<boolean name="face_normals" value="true"/><ref id="mat-{material}" name="bsdf"/></shape>'
        )
    bsdfs = [
        f'<bsdf type="itu-radio-material" id="{ident}"><string name="type" value="{m}"/>'
        f'<float name="thickness" value="{thickness_m}"/>'
        f'<float name="scattering_coefficient" value="{scattering_coefficient}"/></bsdf>'
        for m, ident in mats.items()
    ]
    path = folder / "scene.xml"
    path.write_text('<scene version="2.1.0">' + "".join(bsdfs + shapes) + "</scene>", encoding="utf-8")
    return path


class SionnaRtModel(ChannelModel):
    """Sionna RT paths of the room (see the module's doc).

    Args:
        room, channel: as :class:`~opencsi.twin.channel.model.ChannelModel`.
        max_depth: interactions per path (default ``[channel] max_reflection_order``, at most 6).
        diffuse_reflection: trace diffuse reflections (with ``scattering_coefficient`` > 0).
        scattering_coefficient: Sionna's S of every material (0: specular only).
        diffraction: trace (wedge) diffraction.
        samples_per_src: rays shot from each Dot to find path candidates.
        thickness_m: slab thickness of every material (see the module's doc).
        seed: the solver's seed (its ray sampling).

    The ``[channel]`` table's other keys are these parameters, declared in :class:`SionnaRtParams`.
    """

    #: the declared parameters, with units and ranges: the config parser checks the keys against it
    Params = SionnaRtParams

    def __init__(
        self,
        room: Room,
        channel: ChannelConfig,
        *,
        max_depth: int | None = None,
        diffuse_reflection: bool = False,
        scattering_coefficient: float = 0.0,
        diffraction: bool = False,
        samples_per_src: int = 200_000,
        thickness_m: float = 10.0,
        seed: int = 42,
    ) -> None:
        super().__init__(room, channel)
        self.max_depth = int(min(channel.max_reflection_order, 6) if max_depth is None else max_depth)
        if not 0 <= self.max_depth <= 12:
            raise ValueError(f"max_depth must be 0..12, got {self.max_depth}")
        if not 0.0 <= scattering_coefficient <= 1.0:
            raise ValueError(f"scattering_coefficient must be in [0, 1], got {scattering_coefficient}")
        self.diffuse_reflection = bool(diffuse_reflection)
        self.diffraction = bool(diffraction)
        self.samples_per_src = int(samples_per_src)
        self.seed = int(seed)
        mi, rt = import_sionna()
        self._mi, self._rt = mi, rt
        self._tmp = tempfile.TemporaryDirectory(prefix="opencsi-sionna-")
        xml = scene_xml(room, Path(self._tmp.name), thickness_m, scattering_coefficient)
        self.scene = rt.load_scene(str(xml), merge_shapes=False)
        self.scene.frequency = self.fc_hz
        # Sionna RT's default candidate generator is not deterministic, a fixed seed notwithstanding: "By
        # default, this solver does not guarantee deterministic results, even when the seed parameter is
        # fixed. Only when setting the deterministic argument to True are results deterministic"
        # (sionna.rt.PathSolver's documentation, sionna-rt 2.2; see also
        # https://github.com/NVlabs/sionna/discussions/1142). Its threads claim each specular chain through
        # atomic counters (dr.scatter_inc), so which ray's hit points stand for a path, and the paths' order,
        # follow the thread schedule, and the image method's float32 result moves in its last bits: two
        # identical calls on Dr.Jit's LLVM backend under load differed by 1.4e-5 of the largest response.
        # The deterministic generator gives each chain to its lowest sample index (at some extra memory);
        # nothing downstream reduces across threads, so identical calls are then bitwise identical.
        self._solver = rt.PathSolver(deterministic=True)
        self._arrays = {}

    def _array(self, slants_deg: tuple[float, ...]):
        rt = self._rt
        name = "opencsi-" + "_".join(f"{s:+.4f}" for s in slants_deg)
        if name not in self._arrays:
            # optional (the sionna extra): loaded when the engine starts
            from sionna.rt.antenna_pattern import polarization_registry, register_polarization

            if name not in polarization_registry.list():
                register_polarization(name, [float(np.deg2rad(s)) for s in slants_deg])
            self._arrays[name] = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization=name)
        return self._arrays[name]

    def _trace(self, dot, rx_m: np.ndarray):
        """``(a [L, n_dot_ports, n], tau [L, n], theta_t [L, n], los [L, n])`` from one Dot."""
        mi, rt = self._mi, self._rt
        scene = self.scene
        for name in list(scene.transmitters) + list(scene.receivers):
            scene.remove(name)
        scene.tx_array = self._array(tuple(dot.polarization_deg))
        # Sionna evaluates the receive pattern toward the arrival (minus the propagation direction): its phi
        # unit vector is minus ours, so the slant enters with the opposite sign
        scene.rx_array = self._array((-float(self.channel.rx_polarization_deg),))
        scene.add(rt.Transmitter("dot", position=mi.Point3f(*[float(x) for x in dot.position_m])))
        for i, p in enumerate(rx_m):
            scene.add(rt.Receiver(f"rx{i}", position=mi.Point3f(*[float(x) for x in p])))
        paths = self._solver(
            scene,
            max_depth=self.max_depth,
            max_num_paths_per_src=1_000_000,
            samples_per_src=self.samples_per_src,
            synthetic_array=True,
            los=True,
            specular_reflection=True,
            diffuse_reflection=self.diffuse_reflection,
            refraction=False,
            diffraction=self.diffraction,
            seed=self.seed,
        )
        a_re, a_im = paths.a
        a = (np.array(a_re) + 1j * np.array(a_im))[:, 0, 0]  # [L, n_ports, n]
        tau = np.array(paths.tau)
        tau = tau[:, 0] if tau.ndim == 3 else tau[:, 0, 0, 0]  # [L, n]
        theta_t = np.array(paths.theta_t)
        theta_t = theta_t[:, 0] if theta_t.ndim == 3 else theta_t[:, 0, 0, 0]
        inter = np.array(paths.interactions)
        inter = inter[:, :, 0] if inter.ndim == 4 else inter[:, :, 0, 0, 0]  # [depth, L, n]
        valid = np.array(paths.valid)
        valid = valid[:, 0] if valid.ndim == 3 else valid[:, 0, 0, 0]
        a = np.where(valid[:, None, :], a, 0)
        los = valid & np.all(inter == 0, axis=0)
        return a, np.where(valid, tau, 0.0), theta_t, los

    def paths(self, positions_m: np.ndarray) -> Paths:
        """Sionna RT paths to ``[L, 3]`` antenna positions, as :class:`~opencsi.twin.channel.paths.Paths`."""
        rx = self.check_positions(positions_m)
        port_dot = np.concatenate([np.full(len(d.polarization_deg), i) for i, d in enumerate(self.room.dots)])
        delays, gains, path_dot, is_los = [], [], [], []
        for di, dot in enumerate(self.room.dots):
            a, tau, theta_t, los = self._trace(dot, rx)
            a = a * dot_pattern(np.cos(theta_t), dot.front_to_back_db)[:, None, :]
            tau = np.where(np.abs(a).sum(1) > 0, tau, 1e-9)  # unused slots: zero gain
            # Paths flags one path per Dot as the direct one: its first; a position without one gets zero
            first = np.argmax(los, axis=1)
            has = los.any(axis=1)
            rows = np.arange(len(rx))
            a0 = np.where(has[:, None], a[rows, :, first], 0)
            t0 = np.where(has, tau[rows, first], np.linalg.norm(rx - dot.position_m, axis=1) / 299_792_458.0)
            a[rows[has], :, first[has]] = 0
            a = np.concatenate([a0[:, :, None], a], axis=2)
            tau = np.concatenate([t0[:, None], tau], axis=1)
            g = np.zeros((len(rx), len(port_dot), a.shape[-1]), dtype=np.complex128)
            g[:, port_dot == di] = a
            delays.append(tau)
            gains.append(g)
            path_dot.append(np.full(a.shape[-1], di))
            flag = np.zeros(a.shape[-1], dtype=bool)
            flag[0] = True
            is_los.append(flag)
        return Paths(
            delay_s=np.concatenate(delays, axis=1),
            gain=np.concatenate(gains, axis=2),
            path_dot=np.concatenate(path_dot),
            port_dot=port_dot,
            is_los=np.concatenate(is_los),
            fc_hz=self.fc_hz,
        )

    def frequency_response(
        self, positions_m: np.ndarray, f_offset_hz: np.ndarray, times_s: np.ndarray | None = None
    ) -> np.ndarray:
        return cfr(self.paths(positions_m), f_offset_hz)
