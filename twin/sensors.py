"""The Thymio II ground IR sensor model: pure numpy, shared by the PyBullet twin and the Vicon replay.

A ground sensor sees the floor's reflectance through a Gaussian-weighted patch (2 x 2 cm, spatial sd
0.4 cm in Enki); its reading is a sigmoid of that grey level with a per-sensor gain and offset, plus
Gaussian noise (reference.md §2: Enki's ``cFactor 0.44, sFactor 9, mFactor 884, aFactor 60``, noise sd 10;
the per-sensor gain/offset and the noise are fitted to the real robot's Vicon recordings by
:mod:`studies.thymio_vicon`, see ``assets/thymio/README.md``)::

    raw_i = gain_i * sigmoid(slope * (grey_i - centre)) + offset_i + noise

The firmware then rescales ``prox.ground.delta`` on the fly from a running maximum (docs/reference.md §2);
:class:`RunningMaxRescaler` models that (the exact firmware rule is not documented: the model keeps a
running maximum ``M_i`` of the raw value and reports ``raw_i * ref / max(M_i, ref)``, so a floor brighter
than ``ref`` lowers every later reading; that is why the follower calibrates at start-up and never fixes
thresholds).

The patch is applied once to the whole floor raster (:func:`blur_reflectance`, a convolution with the
truncated Gaussian kernel), after which a reading is a bilinear lookup: fast enough for a 10 Hz sensor in
a twin that runs at more than 100x real time, and smooth in the pose (the Vicon fit needs gradients).

Raster convention (the same as :mod:`opencsi.twin.floor`): ``reflectance[row, col]`` float32 in 0..1 (1 =
white),
row index along +y, column index along +x, pixel ``(row, col)`` covering
``x in [x0 + col*px, x0 + (col+1)*px)`` and ``y in [y0 + row*px, y0 + (row+1)*px)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from opencsi.core.thymio import GEOMETRY

#: ground sensors 72 mm ahead of the axle midpoint, 11.5 mm left and right (Enki, ros-thymio, Webots;
#: assets/thymio/twin.toml [geometry])
SENSOR_X_M = GEOMETRY.ground_sensor_x_m
SENSOR_Y_M = GEOMETRY.ground_sensor_y_m


@dataclass(frozen=True)
class GroundSensorParams:
    """Parameters of the two ground sensors (index 0 = left, 1 = right).

    Attributes:
        x_m, y_m: sensor position in the robot frame (x forward, y left); left at ``+y_m``, right at ``-y_m``.
        patch_m: side of the square patch each sensor integrates over (Enki: 2 cm).
        spatial_sd_m: sd of the Gaussian weight over the patch (Enki: 0.4 cm).
        centre, slope: sigmoid centre (grey level 0..1) and slope (Enki cFactor 0.44, sFactor 9).
        gain, offset: per-sensor ``(left, right)`` gain and offset in ``prox.ground.delta`` units
            (Enki mFactor 884, aFactor 60).
        noise_sd: Gaussian noise sd per reading, in delta units (Enki: 10).
        rate_hz: update rate of the readings (Thymio API ``prox`` event: 10 Hz).
        rescale_ref: reference of the running-maximum rescaling (delta units); ``None`` disables it.
    """

    x_m: float = SENSOR_X_M
    y_m: float = SENSOR_Y_M
    patch_m: float = 0.02
    spatial_sd_m: float = 0.004
    centre: float = 0.44
    slope: float = 9.0
    gain: tuple[float, float] = (884.0, 884.0)
    offset: tuple[float, float] = (60.0, 60.0)
    noise_sd: float = 10.0
    rate_hz: float = 10.0
    rescale_ref: float | None = 1023.0

    def sensor_points_m(self, pose_xyyaw: np.ndarray) -> np.ndarray:
        """World positions of both sensors.

        Args:
            pose_xyyaw: ``[..., 3]`` float (x_m, y_m, yaw_rad) of the axle midpoint.

        Returns:
            ``[..., 2, 2]`` float64: ``[..., sensor (left, right), (x_m, y_m)]``.
        """
        pose = np.asarray(pose_xyyaw, dtype=np.float64)
        c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
        out = np.empty(pose.shape[:-1] + (2, 2))
        for i, sy in enumerate((self.y_m, -self.y_m)):
            out[..., i, 0] = pose[..., 0] + self.x_m * c - sy * s
            out[..., i, 1] = pose[..., 1] + self.x_m * s + sy * c
        return out


def gaussian_patch_weights(px_m: float, patch_m: float, spatial_sd_m: float) -> np.ndarray:
    """One axis of the sensor's patch weights: ``[k]`` float64 summing to 1, ``k`` odd, covering ``patch_m``
    at ``px_m`` (the 2-D patch is their outer product: :func:`blur_reflectance` applies it axis by axis)."""
    half = max(int(round(patch_m / 2 / px_m)), 0)
    d = np.arange(-half, half + 1) * px_m
    g = np.exp(-0.5 * (d / max(spatial_sd_m, 1e-9)) ** 2)
    return g / g.sum()


def blur_reflectance(
    reflectance: np.ndarray, px_m: float, params: GroundSensorParams, border_value: float = 1.0
) -> np.ndarray:
    """Convolve a reflectance raster with the sensor's patch: ``[H, W]`` float32 -> ``[H, W]`` float32.

    Pixels beyond the raster count as ``border_value`` (a white floor by default). The Gaussian patch is
    separable: one pass along each axis (a third of the time of the 2-D filter on a floor's raster, which
    a workbench run makes for every floor; the two differ by about 2e-7, float32's rounding, which moves
    no reading of the follower suite).
    """
    # heavy (OpenCV): loaded when a floor is first blurred, not at import
    import cv2

    g = gaussian_patch_weights(px_m, params.patch_m, params.spatial_sd_m).astype(np.float32)
    src = np.asarray(reflectance, dtype=np.float32)
    if border_value == 0.0:
        return cv2.sepFilter2D(src, -1, g, g, borderType=cv2.BORDER_CONSTANT)
    b = np.float32(border_value)
    return cv2.sepFilter2D(src - b, -1, g, g, borderType=cv2.BORDER_CONSTANT) + b


def sample_bilinear(
    raster: np.ndarray,
    origin_m: tuple[float, float],
    px_m: float,
    points_m: np.ndarray,
    border_value: float = 1.0,
) -> np.ndarray:
    """Bilinear lookup of ``raster`` at world points ``[..., 2]`` (x_m, y_m) -> ``[...]`` float64.

    Pixel centres sit at ``origin + (index + 0.5) * px``; points off the raster read ``border_value``.
    """
    pts = np.asarray(points_m, dtype=np.float64)
    h, w = raster.shape
    u = (pts[..., 0] - origin_m[0]) / px_m - 0.5
    v = (pts[..., 1] - origin_m[1]) / px_m - 0.5
    c0 = np.floor(u).astype(np.int64)
    r0 = np.floor(v).astype(np.int64)
    fu, fv = u - c0, v - r0
    out = np.zeros(pts.shape[:-1])
    for dr, wv in ((0, 1 - fv), (1, fv)):
        for dc, wu in ((0, 1 - fu), (1, fu)):
            r, c = r0 + dr, c0 + dc
            inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
            val = np.where(inside, raster[np.clip(r, 0, h - 1), np.clip(c, 0, w - 1)], border_value)
            out += wv * wu * val
    return out


def sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function, elementwise."""
    return 1.0 / (1.0 + np.exp(-x))


def response(grey: np.ndarray, params: GroundSensorParams) -> np.ndarray:
    """Noise-free raw reading of grey levels ``[..., 2]`` (left, right; 0..1) -> ``[..., 2]`` delta units."""
    g = np.asarray(grey, dtype=np.float64)
    gain = np.asarray(params.gain, dtype=np.float64)
    offset = np.asarray(params.offset, dtype=np.float64)
    return gain * sigmoid(params.slope * (g - params.centre)) + offset


#: ``prox.ground.reflected`` saturates at the ADC's top (Thymio API: ambiant and reflected 0..1023)
READING_MAX = 1023.0


def subtract_ambient(delta: np.ndarray, ambient: np.ndarray | None) -> np.ndarray:
    """``prox.ground.delta`` under ambient infrared light, as the firmware computes it.

    The firmware reads each ground sensor twice, its emitter off (``prox.ground.ambiant``) and on
    (``prox.ground.reflected``), and reports ``delta = reflected - ambiant`` (Thymio API, "Ground"). The
    reflected reading holds the ambient light too and saturates at 1023 (a saturated IR receiver no longer
    follows the light: Mobots' answer on the Aseba forum, "Proximity sensors"), so with ``delta`` the
    reading in the dark, the reported one is ``min(ambient + delta, 1023) - ambient``: unchanged while the
    sum fits, and squeezed towards 0 on white under strong light.
    """
    if ambient is None:
        return delta
    amb = np.minimum(np.asarray(ambient, dtype=np.float64), READING_MAX)
    return np.minimum(amb + delta, READING_MAX) - amb


@dataclass
class RunningMaxRescaler:
    """The firmware's on-the-fly rescaling of ``prox.ground.delta`` from a running maximum (stateful).

    ``reported_i = raw_i * ref / max(M_i, ref)`` with ``M_i`` the running maximum of ``raw_i``; clipped to
    0..1023 and rounded to int. With ``ref=None`` it only clips and rounds.
    """

    ref: float | None = 1023.0
    running_max: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __call__(self, raw: np.ndarray) -> tuple[int, int]:
        raw = np.asarray(raw, dtype=np.float64)
        if self.ref is not None:
            self.running_max = np.maximum(self.running_max, raw)
            raw = raw * self.ref / np.maximum(self.running_max, self.ref)
        out = np.clip(np.rint(raw), 0, 1023).astype(int)
        return int(out[0]), int(out[1])

    def pair(self, left: float, right: float) -> tuple[int, int]:
        """:meth:`__call__` on two plain floats (the same arithmetic, without numpy's per-call cost)."""
        if self.ref is not None:
            m = self.running_max
            m0, m1 = float(m[0]), float(m[1])
            m0, m1 = (left if left > m0 else m0), (right if right > m1 else m1)
            m[0], m[1] = m0, m1
            ref = self.ref
            left = left * ref / (m0 if m0 > ref else ref)
            right = right * ref / (m1 if m1 > ref else ref)
        return min(max(round(left), 0), 1023), min(max(round(right), 0), 1023)


class GroundSensorModel:
    """Both ground sensors over one floor: pose -> ``(left, right)`` ``prox.ground.delta`` (stateful).

    Args:
        reflectance: ``[H, W]`` float32 raster, 0..1 (see the module's raster convention); None where
            ``blurred`` is given.
        origin_m: world (x, y) of the raster's corner ``(row 0, col 0)``.
        px_m: pixel size in metres (the twin uses at most 1 mm).
        params: sensor parameters.
        rng: source of the reading noise.
        ambient: ``prox.ground.ambiant`` at floor points (:meth:`opencsi.twin.floor.Floor.ambient`), or None.
        blurred: :func:`blur_reflectance` of the raster with ``params``, made already (a floor's worlds
            share it), instead of ``reflectance``.
    """

    def __init__(
        self,
        reflectance: np.ndarray | None,
        origin_m: tuple[float, float],
        px_m: float,
        params: GroundSensorParams,
        rng: np.random.Generator,
        ambient=None,
        blurred: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.ambient = ambient
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        self.px_m = float(px_m)
        if blurred is None:
            if reflectance is None:
                raise ValueError("GroundSensorModel needs a reflectance raster or its blurred version")
            blurred = blur_reflectance(reflectance, px_m, params)
        self.blurred = blurred
        self.rescaler = RunningMaxRescaler(params.rescale_ref)
        self.rng = rng

    #: reading noise drawn this many readings at a time (the same sequence as one draw per reading)
    NOISE_BLOCK = 256

    @property
    def rng(self) -> np.random.Generator:
        """The source of the reading noise (setting it starts its sequence afresh)."""
        return self._rng

    @rng.setter
    def rng(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._noise: list[list[float]] = []
        self._next = 0

    def _lookup(self, x_m: float, y_m: float) -> float:
        """:func:`sample_bilinear` of the blurred raster at one point, in plain floats (a reading is two
        points: numpy's per-call cost would be most of it)."""
        h, w = self.blurred.shape
        u = (x_m - self.origin_m[0]) / self.px_m - 0.5
        v = (y_m - self.origin_m[1]) / self.px_m - 0.5
        c0, r0 = math.floor(u), math.floor(v)
        fu, fv = u - c0, v - r0
        out = 0.0
        for dr, wv in ((0, 1.0 - fv), (1, fv)):
            for dc, wu in ((0, 1.0 - fu), (1, fu)):
                r, c = r0 + dr, c0 + dc
                val = float(self.blurred[r, c]) if 0 <= r < h and 0 <= c < w else 1.0
                out += wv * wu * val
        return out

    def grey(self, pose_xyyaw: np.ndarray) -> np.ndarray:
        """Patch grey levels ``[..., 2]`` at poses ``[..., 3]``."""
        pts = self.params.sensor_points_m(pose_xyyaw)
        return sample_bilinear(self.blurred, self.origin_m, self.px_m, pts)

    def read(self, pose_xyyaw: np.ndarray) -> tuple[int, int]:
        """One noisy, rescaled reading at one pose ``[3]``."""
        x, y, yaw = (float(v) for v in pose_xyyaw)
        return self.read_xy(x, y, yaw)

    def read_xy(self, x_m: float, y_m: float, yaw_rad: float) -> tuple[int, int]:
        """:meth:`read` at a pose given as three floats: the arithmetic of :meth:`read`'s numpy functions
        (:meth:`GroundSensorParams.sensor_points_m`, :func:`response`, :class:`RunningMaxRescaler`) on
        plain floats, and the noise drawn in blocks (a 10 Hz sensor in a twin at 100x real time)."""
        p = self.params
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        fx, sy = p.x_m, p.y_m
        lx, ly = x_m + fx * c - sy * s, y_m + fx * s + sy * c
        rx, ry = x_m + fx * c - (-sy) * s, y_m + fx * s + (-sy) * c
        g0, g1 = self._lookup(lx, ly), self._lookup(rx, ry)
        if self._next >= len(self._noise):
            self._noise = self._rng.normal(0.0, p.noise_sd, size=(self.NOISE_BLOCK, 2)).tolist()
            self._next = 0
        n0, n1 = self._noise[self._next]
        self._next += 1
        r0 = p.gain[0] * (1.0 / (1.0 + math.exp(-(p.slope * (g0 - p.centre))))) + p.offset[0] + n0
        r1 = p.gain[1] * (1.0 / (1.0 + math.exp(-(p.slope * (g1 - p.centre))))) + p.offset[1] + n1
        if self.ambient is not None:
            pts = np.array([[lx, ly], [rx, ry]])
            r0, r1 = (float(v) for v in subtract_ambient(np.array([r0, r1]), self.ambient(pts)))
        return self.rescaler.pair(r0, r1)
