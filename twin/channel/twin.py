"""The channel twin end to end: channel model -> pilots -> srsLTE's estimate, streamed by location.

:class:`ChannelTwin` holds what is fixed for a run (the channel model of ``[channel] model`` with its room
and the configured Dots, the per-port hardware offsets of the seed, the noise reference); it is the layer
every channel model shares (:mod:`opencsi.twin.channel.model`): srsLTE's estimator, noise, impairments, drift
and
file faults; :func:`generate_snapshots` streams CSI for any number
of positions in chunks, vectorized over the positions of a chunk and over subframes, never holding the
whole map.

Randomness, all from ``numpy.random.SeedSequence`` (so results do not depend on chunking or order):

* the geometry: none (the room file's own scatterer seed);
* the hardware (per-port offsets, clock drift): ``SeedSequence([seed, 0])``;
* the ports' slow gain drift over the survey, when configured: ``SeedSequence([seed, 2])``;
* recording ``i`` (location ``i`` of a generated map, or the ``i``-th recording of a :class:`SimRadio`):
  ``SeedSequence([seed, 1, i])`` spawns independent streams for impairments, noise and file faults.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from opencsi.config import ChannelConfig
from opencsi.errors import ConfigError
from opencsi.twin.channel import lte
from opencsi.twin.channel.drift import GainDrift
from opencsi.twin.channel.faults import write_recording
from opencsi.twin.channel.geometry import Room, load_room
from opencsi.twin.channel.model import ImageSourceModel
from opencsi.twin.channel.paths import Paths, cfr_exact

log = logging.getLogger(__name__)


def lte_params_from_config(cfg: ChannelConfig) -> lte.LteParams:
    """The estimator and impairment parameters of a ``[channel]`` section."""
    return lte.LteParams(
        pci=cfg.pci,
        n_subcarriers=cfg.n_subcarriers,
        evm_floor_db=cfg.evm_floor_db,
        port23_extra_noise_db=cfg.port23_extra_noise_db,
        timing_drift_ppm=cfg.timing_drift_ppm,
        timing_jitter_s=cfg.timing_jitter_ns * 1e-9,
        port_gain_sd_db=cfg.port_gain_sd_db,
        gain_step_rate=cfg.gain_step_rate,
        gain_step_db=cfg.gain_step_db,
        cfo_sd=cfg.cfo_sd,
        reduced_crs_fraction=cfg.reduced_crs_fraction if cfg.reduced_crs else 0.0,
    )


def room_for_config(cfg: ChannelConfig, base_dir=None) -> Room:
    """The configured room with the Dots moved to ``cfg.dots`` (a relative room path: from ``base_dir``,
    the config file's folder, first)."""
    room = load_room(cfg.room, base_dir)
    if not cfg.dots:
        return room
    if len(cfg.dots) != len(room.dots):
        raise ConfigError(
            f"channel.dots: {len(cfg.dots)} positions given but room {room.name!r} ({room.source}) has "
            f"{len(room.dots)} Dots; give one position per Dot"
        )
    dots = tuple(
        dataclasses.replace(d, position_m=np.asarray(p, dtype=np.float64))
        for d, p in zip(room.dots, cfg.dots, strict=True)
    )
    room = dataclasses.replace(room, dots=dots)
    for d in dots:
        if not room.contains(d.position_m[None])[0]:
            raise ConfigError(f"channel.dots: Dot at {d.position_m.tolist()} is outside room {room.name!r}")
    return room


@dataclass(frozen=True)
class Chunk:
    """CSI for ``C`` locations of ``T`` subframes each, as srsLTE would report it.

    Attributes:
        location_index: ``[C]`` int64 index of each location in the positions given.
        position_m: ``[C, 3]`` float64 antenna positions.
        tti: ``[C, T]`` int64 TTIs.
        csi: ``[C, T, 4, n_subcarriers]`` complex64 channel estimates (linear amplitude, radians).
        metrics: ``[C, T, 21]`` float32 ``else.txt`` rows (columns as ``ELSE_FIELDS``).
        info: ``[C, T, 5]`` float32 ``info.txt`` rows.
        reduced: ``[C, T]`` bool, True where the subframe has the reduced-CRS fault.
    """

    location_index: np.ndarray
    position_m: np.ndarray
    tti: np.ndarray
    csi: np.ndarray
    metrics: np.ndarray
    info: np.ndarray
    reduced: np.ndarray


def image_source_model(cfg: ChannelConfig):
    """The built-in image-source model on ``cfg``'s room (``[channel]``'s extra keys its parameters): the
    twin's own default. Any other ``model`` is a part the registry builds (``make_channel_model``)."""
    if cfg.model != "image-source":
        raise ConfigError(
            f"channel.model = {cfg.model!r}: build it with opencsi.registry.make_channel_model(channel) and "
            "pass it as model="
        )
    return ImageSourceModel(room_for_config(cfg), cfg, **dict(cfg.params))


class ChannelModelError(ConfigError):
    """A channel model's answer that is not a channel: wrong shape, real or non-numeric values, NaN or inf."""


def _model_name(model) -> str:
    """``channel model FILE:Class`` for a plug-in loaded from a file, ``module:Class`` otherwise."""
    cls = type(model)
    where = cls.__module__
    if not where.startswith("opencsi."):
        where = getattr(sys.modules.get(where), "__file__", None) or where
    return f"channel model {where}:{cls.__qualname__}"


def checked_response(model, h, shape: tuple[int, int, int]) -> np.ndarray:
    """A model's ``frequency_response`` as complex64 ``shape`` (``[L, ports, K]``), or a
    :class:`ChannelModelError` naming the model and what is wrong (a store of NaN amplitudes, or of a
    real-valued "channel" with no phase, is never written)."""
    name = _model_name(model)
    a = np.asarray(h)
    if a.dtype.kind != "c":
        raise ChannelModelError(
            f"{name}: frequency_response returned {a.dtype} values, not complex (a response has a phase)"
        )
    if a.shape != shape:
        raise ChannelModelError(f"{name}: frequency_response returned shape {a.shape}, expected {shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        at = np.argwhere(bad)[0].tolist()
        raise ChannelModelError(
            f"{name}: frequency_response returned {int(bad.sum())} NaN or inf value(s), first at [L, port, "
            f"K] = {at}"
        )
    return a.astype(np.complex64, copy=False)


class ChannelTwin:
    """The channel of one configuration and seed.

    Args:
        cfg: the ``[channel]`` section.
        seed: overrides ``cfg.seed`` (noise, impairments, faults only; never the geometry).
        model: the channel model (:func:`opencsi.registry.make_channel_model` builds the one ``cfg.model``
            names, with a config file's relative paths resolved; :func:`opencsi.registry.make_channel`
            builds the whole twin). Default: the built-in image-source model on ``cfg``'s room, which is
            all a ``cfg`` with ``model = "image-source"`` can mean.
    """

    def __init__(self, cfg: ChannelConfig, seed: int | None = None, *, model=None) -> None:
        self.cfg = cfg
        self.seed = int(cfg.seed if seed is None else seed)
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        self.model = image_source_model(cfg) if model is None else model
        self.room = self.model.room
        self.params = lte_params_from_config(cfg)
        self.hardware = lte.Hardware.draw(
            np.random.default_rng(np.random.SeedSequence([self.seed, 0])), self.params
        )
        #: slow transmit-gain drift of each port over the survey (None when ``port_gain_drift_db`` is 0)
        self.drift = (
            GainDrift.draw(
                np.random.default_rng(np.random.SeedSequence([self.seed, 2])),
                lte.N_PORTS,
                cfg.port_gain_drift_db,
                cfg.port_gain_drift_tau_s,
            )
            if cfg.port_gain_drift_db > 0
            else None
        )
        self.f_pilot_hz = lte.subcarrier_offsets_hz()[lte.pilot_indices(cfg.pci)]
        centre = np.r_[(self.room.survey_min_m + self.room.survey_max_m) / 2, cfg.antenna_offset_m[2]]
        h0 = self.pilot_channel(centre[None])
        #: received power per RE of port 0 at the survey-area centre: the reference of ``snr_db``
        self.p_ref = float(np.mean(np.abs(h0[0, 0]) ** 2))

    # ---------------------------------------------------------------- geometry (deterministic)

    def antenna_positions(self, positions_m: np.ndarray) -> np.ndarray:
        """``[L, 2]`` floor positions (or ``[L, 3]``) -> ``[L, 3]`` antenna positions (antenna height)."""
        p = np.asarray(positions_m, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] not in (2, 3):
            raise ValueError(f"positions_m must be [L, 2] or [L, 3], got shape {p.shape}")
        if p.shape[1] == 2:
            p = np.c_[p, np.full(len(p), self.cfg.antenna_offset_m[2])]
        inside = self.room.contains(p, margin_m=0.01)
        if not inside.all():
            bad = p[~inside][0].tolist()
            raise ValueError(f"position {bad} is outside room {self.room.name!r} ({self.room.source})")
        return p

    def paths(self, positions_m: np.ndarray) -> Paths:
        """Propagation paths to ``[L, 2|3]`` positions (a model that has them: image-source, Sionna RT)."""
        if not hasattr(self.model, "paths"):
            raise TypeError(f"channel model {type(self.model).__name__} gives no paths")
        return self.model.paths(self.antenna_positions(positions_m))

    def response(
        self, positions_m: np.ndarray, f_offset_hz: np.ndarray, times_s: np.ndarray | None = None
    ) -> np.ndarray:
        """``[L, ports, K]`` complex64 true channel of the model at ``[L, 2|3]`` positions, checked at the
        seam (:func:`checked_response`)."""
        p = self.antenna_positions(positions_m)
        try:
            h = self.model.frequency_response(p, f_offset_hz, times_s)
        except SystemExit as exc:  # a plug-in that exits must not end the run with its code and no word
            raise ChannelModelError(
                f"{_model_name(self.model)}: frequency_response called sys.exit({exc.code!r}); a channel "
                "model must return or raise"
            ) from None
        shape = (p.shape[0], int(getattr(self.model, "n_ports", 4)), int(np.shape(f_offset_hz)[0]))
        return checked_response(self.model, h, shape)

    def pilot_channel(self, positions_m: np.ndarray, times_s: np.ndarray | None = None) -> np.ndarray:
        """``[L, 4, 400]`` complex64 true channel at the pilot subcarriers (no noise, no impairments)."""
        return self.response(positions_m, self.f_pilot_hz, times_s)

    def full_channel(self, positions_m: np.ndarray, times_s: np.ndarray | None = None) -> np.ndarray:
        """``[L, 4, 1200]`` complex64 true channel at every subcarrier."""
        return self.response(positions_m, lte.subcarrier_offsets_hz(), times_s)

    # ---------------------------------------------------------------- randomness per recording

    def recording_streams(self, index: int) -> tuple[np.random.Generator, ...]:
        """Independent generators (impairments, noise, faults) of recording ``index``."""
        children = np.random.SeedSequence([self.seed, 1, int(index)]).spawn(3)
        return tuple(np.random.default_rng(c) for c in children)

    def draws(self, index: int, n_subframes: int) -> lte.Draws:
        """The noise and impairment draws of recording ``index`` (``n_subframes`` subframes)."""
        rng_imp, rng_noise, _ = self.recording_streams(index)
        return lte.Draws.draw(rng_imp, rng_noise, n_subframes, self.params, self.hardware)

    # ---------------------------------------------------------------- estimation

    def simulate(self, positions_m: np.ndarray, indices: np.ndarray, n_subframes: int) -> Chunk:
        """Estimate ``n_subframes`` at each position; recording ``indices[i]`` seeds position ``i`` (and,
        with a port gain drift, is recorded ``indices[i] * recording_interval_s`` into the survey).

        With ``[channel] estimator = "srsran"`` the estimate is srsRAN's own receiver's
        (:mod:`opencsi.hardware.srsran.estimator`)."""
        if self.cfg.estimator == "srsran":
            # the real receiver: a build outside this package, found only when asked for
            from opencsi.hardware.srsran.estimator import simulate as srsran_simulate

            return Chunk(**srsran_simulate(self, positions_m, indices, n_subframes))
        pos = self.antenna_positions(positions_m)
        times_s = np.asarray(indices, dtype=np.float64) * self.cfg.recording_interval_s
        h = self.pilot_channel(pos, times_s)
        if self.drift is not None:
            g_db = self.drift.db(times_s)
            h = (h * (10 ** (g_db / 20))[:, :, None]).astype(np.complex64)  # [L, 4] gains of the ports
        sigma = lte.noise_sigma(h, self.p_ref, self.cfg.snr_db, self.params)
        draws = [self.draws(int(i), n_subframes) for i in indices]
        csi, metrics = lte.estimate(h, sigma, draws, self.hardware, self.params)
        tti = np.stack([d.tti for d in draws])
        info = np.stack([lte.info_rows(t, self.params.pci) for t in tti])
        reduced = np.stack([d.reduced for d in draws])
        return Chunk(
            location_index=np.asarray(indices, dtype=np.int64),
            position_m=pos,
            tti=tti,
            csi=csi,
            metrics=metrics,
            info=info,
            reduced=reduced,
        )

    def simulate_naive(
        self, position_m: np.ndarray, index: int, n_subframes: int, *, recompute_channel: bool = True
    ) -> Chunk:
        """The same as :meth:`simulate` for one position, one subframe at a time (reference, benchmark).

        With ``recompute_channel`` (the naive radio) the channel of the position is computed the obvious
        way (:func:`~opencsi.twin.channel.paths.cfr_exact`) every subframe; without it, once, and only the
        estimation runs per subframe and per port.
        """
        pos = self.antenna_positions(np.asarray(position_m, dtype=np.float64)[None])
        paths = self.paths(pos)  # the naive loop recomputes the channel from paths: a model with paths
        d = self.draws(index, n_subframes)
        csis, rows = [], []
        h = cfr_exact(paths, self.f_pilot_hz)
        for t in range(n_subframes):
            if recompute_channel:
                h = cfr_exact(paths, self.f_pilot_hz)
            sigma = lte.noise_sigma(h, self.p_ref, self.cfg.snr_db, self.params)
            d_t = lte.Draws(
                tti=d.tti[t : t + 1],
                tau_s=d.tau_s[t : t + 1],
                phi0_rad=d.phi0_rad[t : t + 1],
                gain_db=d.gain_db[t : t + 1],
                cfo=d.cfo[t : t + 1],
                reduced=d.reduced[t : t + 1],
                noise=d.noise[t : t + 1],
            )
            c, m = lte.estimate_naive(h[0], sigma[0], d_t, self.hardware, self.params)
            csis.append(c)
            rows.append(m)
        csi = np.concatenate(csis)[None]
        metrics = np.concatenate(rows)[None]
        return Chunk(
            location_index=np.array([index]),
            position_m=pos,
            tti=d.tti[None],
            csi=csi,
            metrics=metrics,
            info=lte.info_rows(d.tti, self.params.pci)[None],
            reduced=d.reduced[None],
        )

    def write_files(
        self,
        chunk: Chunk,
        i: int,
        ce_path,
        else_path,
        info_path,
        *,
        append: bool = False,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Write location ``i`` of ``chunk`` as the three srsLTE files, torn-record fault as configured.

        Returns the indices of the torn subframes.
        """
        if rng is None:
            rng = self.recording_streams(int(chunk.location_index[i]))[2]
        torn = self.cfg.torn_fraction if self.cfg.torn_records else 0.0
        return write_recording(
            ce_path,
            else_path,
            info_path,
            tti=chunk.tti[i],
            csi=chunk.csi[i],
            metrics=chunk.metrics[i],
            info=chunk.info[i],
            torn_fraction=torn,
            rng=rng,
            buffer_bytes=self.cfg.write_buffer_bytes,
            append=append,
        )


def generate_snapshots(
    channel_cfg: ChannelConfig,
    positions_m: np.ndarray,
    n_subframes: int,
    seed: int | None = None,
    *,
    chunk_locations: int = 4,
    start_index: int = 0,
    twin: ChannelTwin | None = None,
) -> Iterator[Chunk]:
    """Stream CSI for many positions, ``chunk_locations`` at a time.

    Args:
        channel_cfg: the ``[channel]`` section.
        positions_m: ``[L, 2]`` floor positions (antenna at the configured height) or ``[L, 3]``.
        n_subframes: subframes per location.
        seed: overrides ``channel_cfg.seed``.
        chunk_locations: locations per chunk (memory: about ``chunk * n_subframes * 4 * n_sc * 8`` bytes
            for the CSI, plus a few times that while estimating).
        start_index: the recording index of the first position (to resume a map: location ``i`` always gets
            the same draws whatever the chunking).
        twin: reuse a :class:`ChannelTwin` built for ``channel_cfg`` and ``seed``.

    Yields:
        :class:`Chunk` of up to ``chunk_locations`` locations, in order.
    """
    if n_subframes <= 0 or chunk_locations <= 0:
        raise ValueError("n_subframes and chunk_locations must be positive")
    tw = twin or ChannelTwin(channel_cfg, seed)
    pos = np.asarray(positions_m, dtype=np.float64)
    for lo in range(0, len(pos), chunk_locations):
        hi = min(len(pos), lo + chunk_locations)
        yield tw.simulate(pos[lo:hi], np.arange(start_index + lo, start_index + hi), n_subframes)
