"""Configuration: TOML files -> frozen, validated dataclasses.

Every key is checked: an unknown key, a value of the wrong type, or a missing required value is a
:class:`~opencsi.errors.ConfigError` naming the file, the dotted key and what was expected (for an unknown
key, the known ones). The defaults are the dataclass defaults below; ``assets/configs/sim.toml`` spells
them all out (a test keeps the two equal).

Backend choice, first match wins: the ``--backend`` flag, ``OPENCSI_BACKEND``, the file's ``backend``,
the default ``"sim"``.

Key names are public interface: add keys, never rename them.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import math
import os
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from opencsi.config.schema import KeyRangeError, Table, key
from opencsi.core.thymio import GEOMETRY
from opencsi.errors import ConfigError
from opencsi.parts import kinds
from opencsi.parts.robot import MOTOR_TARGET_LIMIT

BACKENDS = ("sim", "hardware")
ENV_BACKEND = "OPENCSI_BACKEND"


def _params_field() -> Any:
    """A table's catch-all: the keys that are not fields, as a plugin's keyword parameters (raw TOML
    values, arrays as tuples). Only tables whose class says ``accepts_params`` collect them; elsewhere an
    unknown key is an error."""
    return dataclasses.field(default_factory=dict, hash=False, metadata={"params": True})


#: how far from the origin a floor may reach: a room of the twin is some metres, a hall some tens; a
#: coordinate beyond is a typing mistake (1e300), as is a non-finite one
FLOOR_EXTENT_M = 1000.0
#: consecutive points of a taped line closer than this make a zero-length segment (no direction)
MIN_SEGMENT_M = 1e-4
#: the twin renders a floor as a float32 reflectance raster of its lines' bounding box plus ``margin_m``
#: at ``resolution_m``: at most this many pixels (400 MiB); the paper's floor (8 lines of 5 m, 50 cm
#: apart, 30 cm margin, 1 mm) is 5.6 x 4.1 m = 23 Mpx
MAX_FLOOR_RASTER_PX = 100_000_000
#: Thymio motor targets, in Thymio units, are clipped to ±500 by the firmware (Thymio API:
#: ``motor.*.target`` -500..500); a speed beyond it is a mistake, not a faster robot
THYMIO_TARGET_LIMIT = MOTOR_TARGET_LIMIT
#: srsLTE counts subframes by TTI, which wraps at 10240 (1024 radio frames × 10 subframes, TS 36.211 §4):
#: a stop counted in subframes records at most this many
TTI_MODULO = 10240


@dataclasses.dataclass(frozen=True)
class RobotConfig(Table):
    """``[robot]``: which robot, as a URL."""

    #: ``sim://`` (PyBullet twin), ``sim://ideal`` (kinematic twin), ``serial:///dev/ttyACM0``,
    #: ``socket://HOST:PORT`` (Aseba Playground or any Aseba TCP endpoint), or a scheme a plugin registers
    url: str = "sim://"
    #: empty: the robot the URL's scheme names; else a robot spec (``package.module:Name``,
    #: ``path/to/file.py:Name``, an installed plugin's name) given the URL and this table's other keys
    kind: str = ""
    #: wheel speed per Thymio unit: 0.31–0.34 measured, 0.332 in Enki (docs/reference.md §2); odometry uses it
    speed_mm_s_per_unit: float = key(0.332, unit="mm/s per Thymio unit", gt=0.0, le=1.0)
    #: axle track, wheel contact to wheel contact: 93.5–94 mm (ros-thymio URDF, Enki; docs/reference.md §2);
    #: the default is the Thymio's (``assets/thymio/twin.toml`` ``[geometry]``)
    wheel_base_m: float = key(GEOMETRY.axle_track_m, unit="m", gt=0.0, le=1.0)
    #: ground sensors ahead of the axle midpoint: 72 mm (Enki, ros-thymio; docs/reference.md §2); the survey
    #: records the point between them (the point on the tape)
    ground_sensor_x_m: float = key(GEOMETRY.ground_sensor_x_m, unit="m", ge=0.0, le=1.0)
    #: the keys of this table that are not fields: a plugin robot's keyword parameters
    params: Mapping[str, Any] = _params_field()

    @classmethod
    def accepts_params(cls, raw: Mapping[str, Any]) -> bool:
        return kinds.robot_is_plugin(str(raw.get("kind", "")), str(raw.get("url", cls.url)))


@dataclasses.dataclass(frozen=True)
class LineConfig(Table):
    """``[[floor.lines]]``: one taped polyline, followed from its first point."""

    #: polyline vertices ``[[x_m, y_m], ...]`` in metres, at least two, finite, within ±1 km of the
    #: origin, no two consecutive ones the same point (a zero-length segment has no direction)
    points: tuple[tuple[float, float], ...] = key(unit="m", min_len=2)
    #: a label for plots and logs
    name: str = ""
    #: this line's tape width; 0 = the floor's ``tape_width_m``
    width_m: float = key(0.0, unit="m", ge=0.0, le=0.1)
    #: stretches without tape, ``[[from_m, to_m], ...]`` of arc length along the line (a torn tape)
    gaps_m: tuple[tuple[float, float], ...] = key((), unit="m", ge=0.0)
    #: the tape's reflectance along the line, ``[[s_m, reflectance], ...]`` (0 = black .. 1 = the white
    #: floor), linear between the points and held beyond them (worn tape); empty: black all along
    tape_reflectance: tuple[tuple[float, float], ...] = key((), unit="m, 1", ge=0.0)

    def check(self) -> None:
        for i, (x, y) in enumerate(self.points):
            if not (abs(x) <= FLOOR_EXTENT_M and abs(y) <= FLOOR_EXTENT_M):
                raise KeyRangeError(
                    "points",
                    f"point {i} {[x, y]} is not a finite coordinate within ±{FLOOR_EXTENT_M:g} m of the "
                    "origin",
                )
        for i in range(1, len(self.points)):
            (x0, y0), (x1, y1) = self.points[i - 1], self.points[i]
            if math.hypot(x1 - x0, y1 - y0) < MIN_SEGMENT_M:
                raise KeyRangeError(
                    "points",
                    f"points {i - 1} and {i} ({[x0, y0]}, {[x1, y1]}) are less than "
                    f"{MIN_SEGMENT_M * 1e3:g} mm apart: a zero-length segment has no direction; drop the "
                    "repeated point",
                )
        for s_m, r in self.tape_reflectance:
            if not 0.0 <= r <= 1.0:
                raise KeyRangeError("tape_reflectance", f"reflectances must be in [0, 1]; got {r} at {s_m} m")
        for a, b in self.gaps_m:
            if not a < b:
                raise KeyRangeError("gaps_m", f"a gap [from_m, to_m] needs from_m < to_m; got [{a}, {b}]")


@dataclasses.dataclass(frozen=True)
class AmbientConfig(Table):
    """``[[floor.ambient]]``: a patch of strong ambient infrared light on the floor (sunlight, a lamp).

    The ground sensors subtract ambient light as the firmware does (``prox.ground.delta`` = reflected -
    ambient, both 0..1023; Thymio API), so ambient light alone changes nothing until the reflected reading
    saturates at 1023: under ``level`` the white floor's delta drops to at most ``1023 - level``
    (twin/sensors.py).
    """

    #: the patch's centre ``[x_m, y_m]``
    center_m: tuple[float, float] = key(unit="m", ge=-1000.0, le=1000.0)
    #: radius of full strength
    radius_m: float = key(unit="m", ge=0.0, le=100.0)
    #: ``prox.ground.ambiant`` there, 0..1023 (the sensor's 10-bit range; Thymio API)
    level: float = key(unit="sensor units", ge=0.0, le=1023.0)
    #: width of the soft edge beyond ``radius_m`` over which the level falls to 0
    edge_m: float = key(0.02, unit="m", ge=0.0, le=100.0)


#: the default floor's two lines (a floor that gives none); a painted floor with these traces its own
#: the least white floor around taped lines: the tape's half width and the ground sensors' 2 cm patch
#: beside it (docs/reference.md §2: a Gaussian-weighted 2 x 2 cm patch)
MIN_TAPE_MARGIN_M = 0.05
_DEMO_LINES = (
    LineConfig(points=((1.0, 1.0), (2.0, 1.0)), name="demo-0"),
    LineConfig(points=((1.0, 1.5), (2.0, 1.5)), name="demo-1"),
)


@dataclasses.dataclass(frozen=True)
class FloorConfig(Table):
    """``[floor]``: the tape layout on a light floor."""

    #: black tape width; the paper's rig used 19 mm tape (reference.md §1); the ground sensors sit ±11.5 mm
    #: from the centre line, so tape much wider than 5 cm blinds both
    tape_width_m: float = key(0.019, unit="m", gt=0.0, le=0.1)
    #: raster resolution of the twin's reflectance image, ≤ 1 mm per pixel (the sensors' 2 cm patch)
    resolution_m: float = key(0.001, unit="m", gt=0.0, le=0.001)
    #: floor margin around the tape's bounding box (a painted floor: white around its image); at least
    #: 5 cm for taped lines: the twin's raster must hold the tape's width and the ground sensors' 2 cm
    #: patch beside it (it reads white beyond the raster, and a line with no margin left its tape off the
    #: raster: the start-up sweep saw no tape)
    margin_m: float = key(0.3, unit="m", ge=0.0, le=10.0)
    #: the taped lines, surveyed in this order; on a painted floor (``image``) the centrelines to follow
    #: and score, traced from the image when not given (opencsi.floors.painted)
    lines: tuple[LineConfig, ...] = key(_DEMO_LINES, min_len=1)
    #: a painted floor: an 8-bit image (PNG; grey, or RGB through its BT.601 luminance) read as the floor's
    #: reflectance (255 = white, 0 = black), instead of tape drawn from ``lines``; a relative path is
    #: taken from the folder of the TOML file that names it
    image: str = ""
    #: the painted floor's pixel size (required with ``image``)
    pixel_m: float = key(0.0, unit="m", ge=0.0, le=0.05)
    #: the world position of the image's lower-left corner
    origin_m: tuple[float, float] = key((0.0, 0.0), unit="m", ge=-1000.0, le=1000.0)
    #: the image turned about ``origin_m``, counter-clockwise
    rotation_deg: float = key(0.0, unit="deg", ge=-360.0, le=360.0)
    #: the bare floor's reflectance (1 = white paper; a grey floor 0.5-0.7)
    floor_reflectance: float = key(1.0, unit="1", ge=0.0, le=1.0)
    #: a mottled (glossy, patterned) floor: spatially smooth reflectance variation of this sd around
    #: ``floor_reflectance``, clipped to 0..1; 0 = uniform
    mottle_sd: float = key(0.0, unit="1", ge=0.0, le=1.0)
    #: the mottle's correlation length
    mottle_scale_m: float = key(0.03, unit="m", gt=0.0, le=10.0)
    #: the mottle's seed (the floor is data: it does not change with the run's seed)
    mottle_seed: int = key(0, unit="1", ge=0)
    #: patches of strong ambient infrared light
    ambient: tuple[AmbientConfig, ...] = ()

    def raster_shape(self) -> tuple[int, int]:
        """(rows, columns) of the twin's reflectance raster of this floor (``twin/floor.py``)."""
        xs = [p[0] for line in self.lines for p in line.points]
        ys = [p[1] for line in self.lines for p in line.points]
        w = max(xs) - min(xs) + 2 * self.margin_m
        h = max(ys) - min(ys) + 2 * self.margin_m
        return int(math.ceil(h / self.resolution_m)) + 1, int(math.ceil(w / self.resolution_m)) + 1

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.image and self.lines is _DEMO_LINES:  # a painted floor without lines: trace them
            from opencsi.floors.painted import traced_lines

            try:
                traced = traced_lines(self.image, self.pixel_m, self.origin_m, self.rotation_deg)
            except ConfigError as exc:
                raise KeyRangeError("image", str(exc)) from None
            lines = tuple(LineConfig(points=pts, name=f"painted-{i}") for i, pts in enumerate(traced))
            object.__setattr__(self, "lines", lines)

    def check(self) -> None:
        if not self.image and self.margin_m < MIN_TAPE_MARGIN_M:
            raise KeyRangeError(
                "margin_m",
                f"must be at least {MIN_TAPE_MARGIN_M} m around taped lines (the sensors' patch beside the "
                f"tape); got {self.margin_m:g}",
            )
        if self.image and self.pixel_m <= 0.0:
            raise KeyRangeError("pixel_m", "a painted floor (image) needs its pixel size, pixel_m > 0")
        if not self.image and self.pixel_m > 0.0:
            raise KeyRangeError("pixel_m", "is the painted floor's pixel size: give image too")


@dataclasses.dataclass(frozen=True)
class SurveyConfig(Table):
    """``[survey]``: how the robot surveys."""

    #: odometric distance between stops; the paper stopped every 1 cm (docs/reference.md §1)
    step_m: float = key(0.01, unit="m", gt=0.0, le=1.0)
    #: consecutive 1 ms subframes recorded per stop (the paper kept about 1000, published ~366); counted
    #: by TTI, which wraps at 10240
    subframes_per_stop: int = key(20, unit="1", ge=1, le=TTI_MODULO)
    #: base speed of the line follower (the original host loop used 100); the firmware clips at 500
    speed: int = key(100, unit="Thymio units", ge=1, le=THYMIO_TARGET_LIMIT)
    #: host loop period: read speeds and sensors, update odometry and follower (the original: 10 ms)
    loop_period_s: float = key(0.01, unit="s", gt=0.0, le=1.0)
    #: wait after stopping, before recording, so the robot is still (odometry keeps integrating)
    settle_s: float = key(0.3, unit="s", ge=0.0, le=60.0)
    #: follower PID on the normalised left-right difference (Thymio units per unit error); tuned in the twin
    kp: float = key(60.0, unit="Thymio units", ge=0.0, le=10_000.0)
    #: integral gain of the follower PID (Thymio units per unit error and second)
    ki: float = key(0.0, unit="Thymio units", ge=0.0, le=10_000.0)
    #: derivative gain of the follower PID (Thymio units per unit error per second)
    kd: float = key(3.0, unit="Thymio units", ge=0.0, le=10_000.0)
    #: steering term clipped to ±max_turn units
    max_turn: float = key(80.0, unit="Thymio units", ge=0.0, le=THYMIO_TARGET_LIMIT)
    #: start-up calibration: turn ±sweep_deg on the tape at turn_speed units
    calibration_sweep_deg: float = key(25.0, unit="deg", gt=0.0, le=180.0)
    #: wheel speed of the calibration sweep's turn on the spot
    calibration_turn_speed: int = key(60, unit="Thymio units", ge=1, le=THYMIO_TARGET_LIMIT)
    #: white under both sensors for this odometric distance: the tape is gone (line end or lost)
    off_tape_m: float = key(0.03, unit="m", gt=0.0, le=1.0)
    #: the tape may end this much before the line's nominal length and still count as its end
    end_tolerance_m: float = key(0.05, unit="m", ge=0.0, le=1.0)
    #: the point whose position a stop records: "antenna" (``[channel] antenna_offset_m`` on the robot, where
    #: the radio measures) or "sensors" (the point between the ground sensors, on the tape)
    record_point: Literal["antenna", "sensors"] = "antenna"


@dataclasses.dataclass(frozen=True)
class RadioConfig(Table):
    """``[radio]``: which radio records the CSI."""

    #: ``sim`` (the channel twin at the robot's true pose), ``srsue`` (the modified srsLTE UE), ``none`` (no
    #: radio: a rig for driving only), or a radio spec (``package.module:Name``, ``path/to/file.py:Name``)
    kind: str = "sim"
    # --- kind = "srsue" (hardware/srsue.py); see assets/configs/hardware.toml for a real rig ---
    #: the modified srsLTE UE and its arguments; the ue.conf path is appended (or replaces "{ue_conf}")
    srsue_command: tuple[str, ...] = key(("srsue",), min_len=1)
    #: the user's ue.conf (empty: the command needs none, e.g. a stand-in)
    ue_conf: str = ""
    #: folder srsue runs in (its three files appear there); empty: a fresh folder beside each stop's
    work_dir: str = ""
    #: stop when ce.txt reaches this many bytes, as the original did (20 MB ≈ 1.1 s); 0: count subframes
    threshold_bytes: int = key(0, unit="B", ge=0)
    #: subcarrier records per subframe in ce.txt (400 pilot positions; reference.md §1.1); at most the 1200
    #: subcarriers of a 20 MHz carrier
    subcarriers: int = key(400, unit="1", ge=1, le=1200)
    #: give up on one try after this long without enough data (the original: 30 s)
    timeout_s: float = key(30.0, unit="s", gt=0.0, le=3600.0)
    #: tries per stop before the recording fails (the original: 10)
    tries: int = key(10, unit="1", ge=1, le=1000)
    #: after SIGINT, wait this long for srsue to flush and exit before SIGKILL
    stop_grace_s: float = key(5.0, unit="s", ge=0.0, le=600.0)
    #: a command run beside srsue to keep the link up, e.g. ["ping", "-i", "0.2", "172.16.0.2"]
    keepalive_command: tuple[str, ...] = ()
    #: the keys of this table that are not fields: a plugin radio's keyword parameters
    params: Mapping[str, Any] = _params_field()

    @classmethod
    def accepts_params(cls, raw: Mapping[str, Any]) -> bool:
        return str(raw.get("kind", cls.kind)) not in kinds.TABLES["radio"].builtins


@dataclasses.dataclass(frozen=True)
class ChannelConfig(Table):
    """``[channel]``: the channel twin (room, Radio Dots, SNR, seed, impairments and faults).

    The geometry (room, Dots, scatterers) never depends on ``seed``; ``seed`` drives only noise,
    impairments and faults (twin/channel).
    """

    #: the channel model that turns antenna positions into per-port frequency responses:
    #: ``image-source`` (twin/channel) or a channel spec; the LTE estimator layer above it is shared
    model: str = "image-source"
    #: a room of the library ``assets/rooms/<room>/`` (``opencsi rooms`` lists them) or a path to a room
    #: ``.toml`` (relative: from the config file's folder first)
    room: str = "default"
    #: Radio Dot positions ``[[x_m, y_m, z_m], ...]``, one per Dot of the room (polarizations and patterns
    #: come from the room file); empty: the room's own (every library room has two Dots 1 m apart on the
    #: ceiling above its survey area, docs/reference.md, "The OpenCSI rig and its survey")
    dots: tuple[tuple[float, float, float], ...] = key((), unit="m", ge=-1000.0, le=1000.0)
    #: per-resource-element thermal SNR of port 0 at the survey-area centre; practical 20–35 dB
    #: (docs/reference.md, "Indoor channel (3GPP TR 38.901 InH-Office)"); the EVM floor below caps it
    snr_db: float = key(30.0, unit="dB", ge=-30.0, le=100.0)
    #: seed of noise and impairments (the geometry's scatterers have their own seed in the room)
    seed: int = key(0, unit="1", ge=0)
    #: wall/floor/ceiling reflections per image path; order 3 gives only ~4 ns delay spread, 4–8 needed
    #: for 20–40 ns (docs/reference.md §4); the image count grows as the cube of the order
    max_reflection_order: int = key(6, unit="1", ge=0, le=12)
    #: include the room's fixed single-bounce scatterers
    scatterers: bool = True
    #: receive antenna on the robot: forward, left of the axle midpoint and height above the floor
    antenna_offset_m: tuple[float, float, float] = key((0.0, 0.0, 0.15), unit="m", ge=-2.0, le=2.0)
    #: slant of the robot's antenna from vertical (a hand-mounted whip is not plumb; couples both ports)
    rx_polarization_deg: float = key(5.0, unit="deg", ge=-90.0, le=90.0)
    #: physical cell id: pilots on subcarriers k ≡ PCI mod 3 (TS 36.211 §6.10.1); 504 ids (TS 36.211 §6.11)
    pci: int = key(1, unit="1", ge=0, le=503)
    #: subcarriers per subframe in ce.txt: 400 (the pilot positions, as the recordings hold) or 1200
    n_subcarriers: int = key(400, unit="1", choices=(400, 1200))
    #: distortion floor of the SNR per resource element (EVM); practical 20–35 dB (docs/reference.md §4)
    evm_floor_db: float = key(30.0, unit="dB", ge=0.0, le=100.0)
    #: ports 2/3 are not averaged over two slots: about 3 dB more noise (docs/reference.md §3)
    port23_extra_noise_db: float = key(3.0, unit="dB", ge=0.0, le=20.0)
    #: sample clock offset; the timing drifts and srsLTE corrects it in whole samples of 43.4 ns
    #: (B200mini TCXO ±2 ppm; the residual after srsLTE's tracking is smaller)
    timing_drift_ppm: float = key(0.5, unit="ppm", ge=-100.0, le=100.0)
    #: per-subframe jitter of the timing estimate
    timing_jitter_ns: float = key(2.0, unit="ns", ge=0.0, le=1000.0)
    #: spread of the fixed per-port gain offsets
    port_gain_sd_db: float = key(0.5, unit="dB", ge=0.0, le=20.0)
    #: probability per subframe of a receive-gain step; 0 = AGC off, as on the paper's rig (reference.md §1)
    gain_step_rate: float = key(0.0, unit="1", ge=0.0, le=1.0)
    #: size of one receive-gain step
    gain_step_db: float = key(1.0, unit="dB", ge=0.0, le=30.0)
    #: slow transmit-gain drift of each antenna port over the survey (its own Tx branch in the Dot:
    #: temperature), dB standard deviation of a stationary process; 0 = off. Not in docs/reference.md: an
    #: assumption for studies of maps recorded over hours or days (twin/channel/drift.py)
    port_gain_drift_db: float = key(0.0, unit="dB", ge=0.0, le=20.0)
    #: correlation time of that drift (squared-exponential covariance: a smooth, thermal drift)
    port_gain_drift_tau_s: float = key(3600.0, unit="s", gt=0.0)
    #: survey time between consecutive recordings of a generated map (the drift's clock): the paper's
    #: 3983 stops took two working days (docs/reference.md §1), about 14.5 s a stop
    recording_interval_s: float = key(14.5, unit="s", gt=0.0)
    #: standard deviation of the reported residual CFO, in subcarrier spacings (under half a spacing)
    cfo_sd: float = key(0.005, unit="subcarrier spacings", ge=0.0, le=0.5)
    #: the reduced-CRS fault: pilots only in the central 6 RBs, "80 of 1200 valid" (reference.md §1.3, §3)
    reduced_crs: bool = True
    #: share of subframes with the reduced-CRS fault: "about half of them" (paper, data processing)
    reduced_crs_fraction: float = key(0.5, unit="1", ge=0.0, le=1.0)
    #: the torn-record fault: overlapping writer threads through 4 KiB buffers (docs/reference.md §1.1, §3)
    torn_records: bool = True
    #: share of measurements torn: "< 1 % of measurements" (paper, data processing)
    torn_fraction: float = key(0.006, unit="1", ge=0.0, le=1.0)
    #: the writer threads' stdio buffer (whole 32-bit words)
    write_buffer_bytes: int = key(4096, unit="B", ge=4, multiple_of=4)
    #: what makes the CSI of the channel: ``model`` (twin/channel/lte.py, srsLTE's estimator as modelled) or
    #: ``srsran`` (srsRAN 4G's own receiver run on the twin's 4-port signal; needs ``opencsi srsran build``)
    estimator: Literal["model", "srsran"] = "model"
    #: with ``estimator = "srsran"``: srsue's ``phy.cfo_ref_mask`` (subframes whose reference-signal CFO
    #: estimate feeds the CFO loop; srsue's default 1023, 0 = none: docs/results/srslte-crosscheck/)
    srsran_cfo_ref_mask: int = key(1023, unit="1", ge=0, le=1023)
    #: the keys of this table that are not fields: the channel model's keyword parameters (a built-in
    #: model's, e.g. ``people = 3``, or a plugin's)
    params: Mapping[str, Any] = _params_field()

    @classmethod
    def accepts_params(cls, raw: Mapping[str, Any]) -> bool:
        # every model, built-in or plugin, takes the table's other keys as its keyword parameters
        return True

    @classmethod
    def params_schema(cls, raw: Mapping[str, Any]) -> type | None:
        """The declared parameters (a :class:`~opencsi.config.schema.Table` dataclass, the model class's
        ``Params``, declared in :mod:`opencsi.config.channels`) of the built-in model ``raw`` names, which
        the parser checks the extra keys against (type, range, a typo named with the keys accepted); None
        for a plugin, whose keys are checked against its signature when it is resolved. The model itself
        is not imported."""
        model = raw.get("model", cls.model)
        declared = kinds.TABLES["channel"].params.get(model) if isinstance(model, str) else None
        if declared is None:
            return None
        module, _, name = declared.partition(":")
        return getattr(importlib.import_module(module), name)


@dataclasses.dataclass(frozen=True)
class FollowerConfig(Table):
    """``[follower]``: the line follower the survey drives with (readings -> both wheel targets)."""

    #: ``pid`` (the default), ``original`` (the OpenCSI host loop's), or a follower spec
    #: (``package.module:Name``, ``path/to/file.py:Name``, an installed plugin's name)
    kind: str = "pid"
    #: every other key of ``[follower]``: the follower's keyword parameters, checked against its signature
    params: Mapping[str, Any] = _params_field()

    @classmethod
    def accepts_params(cls, raw: Mapping[str, Any]) -> bool:
        return True


@dataclasses.dataclass(frozen=True)
class Config(Table):
    """The whole configuration of one run."""

    #: ``sim`` (a twin: ``sim://`` robots, the sim radio) or ``hardware`` (a real robot URL); the
    #: ``--backend`` flag and ``OPENCSI_BACKEND`` beat the file
    backend: Literal["sim", "hardware"] = "sim"
    #: master seed of the run (robot noise, splits); recorded in every result
    seed: int = key(0, unit="1", ge=0)
    robot: RobotConfig = RobotConfig()
    floor: FloorConfig = FloorConfig()
    survey: SurveyConfig = SurveyConfig()
    radio: RadioConfig = RadioConfig()
    channel: ChannelConfig = ChannelConfig()
    follower: FollowerConfig = FollowerConfig()
    #: the file this config was read from (not a key)
    source: str | None = dataclasses.field(default=None, compare=False, metadata={"key": False})
    #: the floor file laid over it (``--floor``; not a key)
    floor_source: str | None = dataclasses.field(default=None, compare=False, metadata={"key": False})

    def check(self) -> None:
        if self.backend == "sim":  # the twin renders the floor; a real floor is not rendered
            rows, cols = self.floor.raster_shape()
            if rows * cols > MAX_FLOOR_RASTER_PX:
                f = self.floor
                raise KeyRangeError(
                    "floor.margin_m",
                    f"the twin's floor raster would be {cols} x {rows} px ({rows * cols * 4 / 2**20:.0f} "
                    f"MiB of float32 at resolution_m {f.resolution_m:g} m with margin_m {f.margin_m:g} m "
                    f"around the lines), over the budget of {MAX_FLOOR_RASTER_PX / 1e6:g} Mpx; reduce "
                    "margin_m or bring the lines closer",
                )


# ------------------------------------------------------------------------------------------ parsing


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " or ".join(repr(a) for a in typing.get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"array of {_type_name(args[0])}"
        return f"array of {len(args)} [{', '.join(_type_name(a) for a in args)}]"
    if dataclasses.is_dataclass(tp):
        return "table"
    if tp is type(None):
        return "nothing"
    return {float: "number", int: "integer", str: "string", bool: "boolean"}.get(tp, str(tp))


def _describe(value: Any) -> str:
    kind = {bool: "boolean", int: "integer", float: "number", str: "string", list: "array", dict: "table"}
    return f"{kind.get(type(value), type(value).__name__)} {value!r}"


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: {key}: {message}")

    def value(self, tp: Any, raw: Any, key: str) -> Any:
        origin = typing.get_origin(tp)
        if dataclasses.is_dataclass(tp):
            if not isinstance(raw, Mapping):
                raise self.fail(key, f"expected a table, got {_describe(raw)}")
            return self.table(tp, raw, key)
        if origin is Literal:
            if raw not in typing.get_args(tp):
                raise self.fail(key, f"expected {_type_name(tp)}, got {_describe(raw)}")
            return raw
        if origin in (typing.Union, types.UnionType):
            for arg in typing.get_args(tp):
                try:
                    return self.value(arg, raw, key)
                except ConfigError:
                    continue
            raise self.fail(key, f"expected {_type_name(tp)}, got {_describe(raw)}")
        if origin is tuple:
            if not isinstance(raw, list):
                raise self.fail(key, f"expected {_type_name(tp)}, got {_describe(raw)}")
            args = typing.get_args(tp)
            if len(args) == 2 and args[1] is Ellipsis:
                return tuple(self.value(args[0], v, f"{key}[{i}]") for i, v in enumerate(raw))
            if len(raw) != len(args):
                raise self.fail(key, f"expected {_type_name(tp)}, got {len(raw)} values")
            pairs = enumerate(zip(args, raw, strict=True))
            return tuple(self.value(a, v, f"{key}[{i}]") for i, (a, v) in pairs)
        if tp is float:
            if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
                raise self.fail(key, f"expected a finite number, got {_describe(raw)}")
            return float(raw)
        if tp is int:
            if isinstance(raw, bool) or not isinstance(raw, int):
                raise self.fail(key, f"expected an integer, got {_describe(raw)}")
            return raw
        if tp is bool or tp is str:
            if type(raw) is not tp:
                raise self.fail(key, f"expected a {_type_name(tp)}, got {_describe(raw)}")
            return raw
        if tp is type(None):
            raise self.fail(key, "no value allowed")
        raise TypeError(f"config type {tp!r} of {key} is not supported")  # a bug in this module

    def table(self, cls: type, raw: Mapping[str, Any], prefix: str) -> Any:
        hints = typing.get_type_hints(cls)
        fields = {
            f.name: f
            for f in dataclasses.fields(cls)
            if f.metadata.get("key", True) and not f.metadata.get("params")
        }
        collects = any(f.metadata.get("params") for f in dataclasses.fields(cls))
        extras: dict[str, Any] = {}
        schema = None
        if collects and cls.accepts_params(raw):
            extras = {k: _frozen(v) for k, v in raw.items() if k not in fields}
            schema_of = getattr(cls, "params_schema", None)
            schema = schema_of(raw) if extras and schema_of is not None else None
            raw = {k: v for k, v in raw.items() if k in fields}
        for name in raw:
            if name not in fields:
                key = f"{prefix}.{name}" if prefix else name
                close = difflib.get_close_matches(name, list(fields), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.fail(key, f"unknown key{hint}; known keys here: {', '.join(fields)}")
        kwargs = {}
        for name, f in fields.items():
            key = f"{prefix}.{name}" if prefix else name
            if name in raw:
                kwargs[name] = self.value(hints[name], raw[name], key)
            elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise self.fail(key, f"missing required value ({_type_name(hints[name])})")
        if extras and schema is not None:
            part = str(raw.get("model", getattr(cls, "model", "this part")))
            extras = self.params(schema, extras, prefix, list(fields), part)
        if extras:
            kwargs["params"] = extras
        try:
            return cls(**kwargs)
        except KeyRangeError as exc:
            raise self.fail(f"{prefix}.{exc.key}" if prefix else exc.key, exc.message) from None
        except ValueError as exc:
            raise self.fail(prefix or "(top level)", str(exc)) from None

    def params(
        self, schema: type, extras: Mapping[str, Any], prefix: str, table_keys: list[str], part: str
    ) -> dict[str, Any]:
        """A built-in part's extra keys checked against its declared parameters ``schema``: an unknown
        key names the closest of the part's parameters and the table's keys, a value is checked for its
        type and range as a table key is. Returns the given keys only, with their parsed values."""
        known = [f.name for f in dataclasses.fields(schema)]
        for name in extras:
            if name not in known:
                key = f"{prefix}.{name}" if prefix else name
                close = difflib.get_close_matches(name, known + table_keys, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise self.fail(
                    key,
                    f"unknown key{hint}; {part!r} takes: {', '.join(known) or '(none)'}; "
                    f"known keys here: {', '.join(table_keys)}",
                )
        parsed = self.table(schema, extras, prefix)
        return {name: getattr(parsed, name) for name in extras}


def _frozen(value: Any) -> Any:
    """A raw TOML value with arrays as tuples (config values are immutable)."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, dict):
        return {k: _frozen(v) for k, v in value.items()}
    return value


def parse_config(data: Mapping[str, Any], source: str = "<config>") -> Config:
    """Validate a TOML document (already parsed) into a :class:`Config`."""
    config = _Parser(source).table(Config, data, "")
    return dataclasses.replace(config, source=source)


def _read_toml(path: Path) -> dict[str, Any]:
    from opencsi.core.door import loads_toml, read_text

    data = loads_toml(read_text(path, "config file"), path)
    floor = data.get("floor")
    if isinstance(floor, dict) and isinstance(floor.get("image"), str) and floor["image"]:
        image = Path(floor["image"]).expanduser()
        if not image.is_absolute():  # a painted floor's image beside the file that names it
            data["floor"] = dict(floor, image=str((path.parent / image).absolute()))
    return data


#: the tables a floor file (``--floor``) may hold: its tape, and the survey settings that go with it
FLOOR_TABLES = ("floor", "survey")


def load_config(
    path: str | Path | None = None,
    *,
    floor: str | Path | None = None,
    backend: str | None = None,
    environ: Mapping[str, str] | None = None,
) -> Config:
    """Read and validate a config (``None``: the built-in defaults), lay a floor over it, resolve the backend.

    Args:
        path: a built-in config name (``"sim"``, ``"paper"``, ...) or a TOML file; keys not given take
            their defaults.
        floor: a built-in floor name (``"paper"``, ``"small"``, ...) or a TOML file whose ``[floor]``
            replaces the config's and whose ``[survey]`` keys override the config's.
        backend: the ``--backend`` flag, which beats ``OPENCSI_BACKEND``, which beats the file.
        environ: the environment to read ``OPENCSI_BACKEND`` from (default ``os.environ``).
    """
    from opencsi.core.paths import resolve

    data: dict[str, Any] = {}
    source = None
    if path is not None:
        p = resolve("config", path)
        data, source = _read_toml(p), str(p)
    floor_source = None
    if floor is not None:
        fp = resolve("floor", floor)
        floor_source = str(fp)
        fdata = _read_toml(fp)
        extra = sorted(set(fdata) - set(FLOOR_TABLES))
        if extra:
            raise ConfigError(f"{fp}: a floor file holds only [floor] and [survey]; found {', '.join(extra)}")
        if "floor" not in fdata:
            raise ConfigError(f"{fp}: a floor file needs a [floor] table")
        data = dict(data, floor=fdata["floor"])
        if "survey" in fdata:
            data["survey"] = {**data.get("survey", {}), **fdata["survey"]}
    label = " + ".join(s for s in (source, floor_source) if s)  # names both files in a key's error
    config = parse_config(data, label) if label else Config()
    config = dataclasses.replace(config, source=source, floor_source=floor_source)
    env = os.environ if environ is None else environ
    for origin, choice in (("--backend", backend), (ENV_BACKEND, env.get(ENV_BACKEND))):
        if choice:
            if choice not in BACKENDS:
                raise ConfigError(f"{origin}: unknown backend {choice!r}; known: {', '.join(BACKENDS)}")
            return dataclasses.replace(config, backend=choice)
    return config
