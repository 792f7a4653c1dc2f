"""Deterministic, spatially consistent propagation paths and their frequency response.

Paths from every Radio Dot to every receiver position, vectorized over positions:

* image sources of the box room up to ``max_order`` reflections (every image of a convex empty box is a
  valid path, docs/reference.md §4), each bounce with its angle-dependent Fresnel coefficient
  (:func:`opencsi.twin.channel.geometry.fresnel`) for the two polarizations;
* single-bounce paths via the room's fixed point scatterers (bistatic radar equation).

Large scale comes from the geometry (free-space spreading ``lambda / (4 pi d)`` of each path), small
scale from the path phases ``exp(-j 2 pi (f_c + f_k) tau)``: with the carrier in the exponent the
channel changes over a wavelength, so fingerprints decorrelate within about lambda/2, as measured
(docs/reference.md, "Indoor channel (3GPP TR 38.901 InH-Office)").

Polarization: a path's gain for a port is ``r^T M t``: ``t`` the port's slant (components along the
spherical unit vectors theta, phi of the departure direction), ``r`` the receive antenna's (along theta,
phi of the arrival's propagation direction), ``M`` the path's 2 x 2 Jones matrix: identity for the direct
path; for an image path the field vector traced through each bounce in that bounce's own TE/TM basis
(:func:`opencsi.twin.channel.bounces.image_path_jones`, exact for a box); a scatterer's random Jones matrix
(XPR
from the room file). The Dots radiate into the room below them (:func:`dot_pattern`), the robot's antenna is
isotropic. The room's obstacles (furniture, a mesh scene's solids) do not reflect specularly; every path
(each segment of an image path's polyline, both legs of a scatterer path) that passes through one loses
its penetration loss (:mod:`opencsi.twin.channel.obstacles`).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from opencsi.twin.channel.bounces import bounce_sequence, image_path_jones, image_path_vertices
from opencsi.twin.channel.geometry import Dot, Room, relative_permittivity
from opencsi.twin.channel.obstacles import moving_box_loss_db, segment_loss_db

C_M_S = 299_792_458.0


@dataclass(frozen=True)
class Paths:
    """Propagation paths to ``L`` receiver positions.

    Attributes:
        delay_s: ``[L, n_paths]`` float64 path delays in seconds.
        gain: ``[L, n_ports, n_paths]`` complex128 complex amplitude of each path for each port, without the
            ``exp(-j 2 pi f tau)`` term (zero for paths of another Dot).
        path_dot: ``[n_paths]`` int index of the Dot each path leaves from.
        port_dot: ``[n_ports]`` int index of the Dot each port belongs to.
        is_los: ``[n_paths]`` bool, True for the direct path of each Dot.
        fc_hz: the carrier frequency the gains were computed at.
    """

    delay_s: np.ndarray
    gain: np.ndarray
    path_dot: np.ndarray
    port_dot: np.ndarray
    is_los: np.ndarray
    fc_hz: float

    @property
    def n_positions(self) -> int:
        return self.delay_s.shape[0]


@dataclass(frozen=True)
class ImageSet:
    """The image sources of one Dot in a box room (independent of the receiver).

    Attributes:
        position_m: ``[n_img, 3]`` image positions.
        hits: ``[n_img, 6]`` int number of bounces on each face (:data:`BOX_SIDES` order).
        parity: ``[n_img, 3]`` float +-1: ``(-1)^m`` per axis; the departure direction from the real source is
            the image-to-receiver direction times this.
    """

    position_m: np.ndarray
    hits: np.ndarray
    parity: np.ndarray


def image_sources(
    source_m: np.ndarray, box_min_m: np.ndarray, box_max_m: np.ndarray, max_order: int
) -> ImageSet:
    """All images of ``source_m`` in the box up to ``max_order`` reflections in total.

    Per axis the image with index ``m`` lies at ``lo + m L + (u if m even else L - u)`` (``u = s - lo``); it
    has bounced ``ceil(|m|/2)`` times on the face it first meets and ``floor(|m|/2)`` times on the other.
    """
    r = np.arange(-max_order, max_order + 1)
    mx, my, mz = np.meshgrid(r, r, r, indexing="ij")
    m = np.stack([mx.ravel(), my.ravel(), mz.ravel()], axis=1)
    m = m[np.abs(m).sum(axis=1) <= max_order]
    # direct path first
    m = m[np.argsort(np.abs(m).sum(axis=1), kind="stable")]
    lo, hi = np.asarray(box_min_m, float), np.asarray(box_max_m, float)
    size = hi - lo
    u = np.asarray(source_m, float) - lo
    even = (m % 2) == 0
    pos = lo + m * size + np.where(even, u, size - u)
    am = np.abs(m)
    first = (am + 1) // 2
    second = am // 2
    hits = np.empty((len(m), 6), dtype=np.int64)
    for axis in range(3):
        pos_side = m[:, axis] > 0  # first bounce on the max face
        hits[:, 2 * axis] = np.where(pos_side, second[:, axis], first[:, axis])
        hits[:, 2 * axis + 1] = np.where(pos_side, first[:, axis], second[:, axis])
    return ImageSet(position_m=pos, hits=hits, parity=np.where(even, 1.0, -1.0))


def dot_pattern(departure_z: np.ndarray, front_to_back_db: float) -> np.ndarray:
    """Amplitude pattern of a ceiling-mounted Dot toward unit directions with z component ``departure_z``.

    A cardioid in power facing the floor (1 straight down, 1/2 at the horizon) with a back lobe
    ``front_to_back_db`` below the peak toward the ceiling: the Dot's housing and the ceiling behind it.
    """
    floor = 10 ** (-front_to_back_db / 20)
    return floor + (1 - floor) * np.sqrt(np.clip((1 - departure_z) / 2, 0.0, 1.0))


def _pol_vector(angle_deg: float | np.ndarray) -> np.ndarray:
    a = np.deg2rad(angle_deg)
    return np.stack([np.cos(a), np.sin(a)], axis=-1)


def compute_paths(
    room: Room,
    positions_m: np.ndarray,
    *,
    fc_hz: float,
    max_order: int,
    rx_polarization_deg: float = 0.0,
    scatterers: bool = True,
    blocking: bool = True,
    moving: tuple = (),
) -> Paths:
    """Paths from every Dot of ``room`` to every position.

    Args:
        room: the room.
        positions_m: ``[L, 3]`` float receiver (antenna) positions in metres, inside the room.
        fc_hz: carrier frequency (reflection coefficients and the spreading ``lambda / 4 pi d`` use it).
        max_order: maximum number of wall/floor/ceiling reflections of an image path.
        rx_polarization_deg: slant of the receive antenna from vertical.
        scatterers: include the single-bounce scatterer paths.
        blocking: paths through the room's obstacles lose their penetration loss.
        moving: boxes that differ per position, ``(lo_m [L, 3], hi_m [L, 3], loss_db)`` each (people in the
            room at each position's recording time, :mod:`opencsi.twin.channel.people`).

    Returns:
        :class:`Paths` with ``n_paths = n_dots * (n_images + n_scatterers)``; the first path of each Dot's
        block is its direct path.
    """
    rx = np.asarray(positions_m, dtype=np.float64)
    if rx.ndim != 2 or rx.shape[1] != 3:
        raise ValueError(f"positions_m must be [L, 3], got shape {rx.shape}")
    eta = np.array([relative_permittivity(m, fc_hz) for m in room.materials])  # [6]
    r_vec = _pol_vector(rx_polarization_deg)  # [2]
    delays, gains, path_dot, is_los = [], [], [], []
    port_dot = np.concatenate([np.full(len(d.polarization_deg), i) for i, d in enumerate(room.dots)])
    for di, dot in enumerate(room.dots):
        blocks = [_image_paths(room, dot, rx, r_vec, eta, fc_hz, max_order, blocking, moving)]
        if scatterers and len(room.scatterers.position_m):
            blocks.append(_scatterer_paths(room, dot, rx, r_vec, fc_hz, blocking, moving))
        n_block = blocks[0][1].shape[-1] + (len(room.scatterers.position_m) if scatterers else 0)
        g_full = np.zeros((len(rx), len(port_dot), n_block), dtype=np.complex128)
        g_full[:, np.flatnonzero(port_dot == di), :] = np.concatenate([g for _, g in blocks], axis=-1)
        delays.append(np.concatenate([t for t, _ in blocks], axis=-1))
        gains.append(g_full)
        path_dot.append(np.full(n_block, di))
        los = np.zeros(n_block, dtype=bool)
        los[0] = True
        is_los.append(los)
    return Paths(
        delay_s=np.concatenate(delays, axis=-1),
        gain=np.concatenate(gains, axis=-1),
        path_dot=np.concatenate(path_dot),
        port_dot=port_dot,
        is_los=np.concatenate(is_los),
        fc_hz=fc_hz,
    )


def _image_paths(
    room: Room,
    dot: Dot,
    rx: np.ndarray,
    r_vec: np.ndarray,
    eta: np.ndarray,
    fc_hz: float,
    max_order: int,
    blocking: bool,
    moving: tuple,
) -> tuple[np.ndarray, np.ndarray]:
    """One Dot's image paths: delays ``[L, n_img]`` s and gains ``[L, n_dot_ports, n_img]``."""
    lam = C_M_S / fc_hz
    t_vec = _pol_vector(np.asarray(dot.polarization_deg))  # [n_dot_ports, 2]
    img = image_sources(dot.position_m, room.box_min_m, room.box_max_m, max_order)
    d = rx[:, None, :] - img.position_m[None, :, :]  # [L, n_img, 3]
    dist = np.linalg.norm(d, axis=-1)  # [L, n_img]
    t_hit, axis_hit = bounce_sequence(img, rx, room.box_min_m, room.box_max_m, max_order)
    jones = image_path_jones(d / dist[..., None], img.parity, axis_hit, eta)  # [L, n_img, 2, 2]
    dep_z = d[..., 2] / dist * img.parity[None, :, 2]
    spread = lam / (4 * np.pi * dist) * dot_pattern(dep_z, dot.front_to_back_db)
    # gain per port: r^T M t, M the path's Jones matrix (theta, phi components at both ends)
    g_img = spread[:, None, :] * np.einsum("a,lnab,pb->lpn", r_vec, jones, t_vec)
    if blocking and room.obstacles:
        verts = image_path_vertices(img, rx, t_hit, room.box_min_m, room.box_max_m)
        loss = segment_loss_db(verts[:, :, :-1], verts[:, :, 1:], room.obstacles, fc_hz).sum(axis=-1)
        g_img = g_img * (10 ** (-loss / 20))[:, None, :]
    if moving:
        verts = image_path_vertices(img, rx, t_hit, room.box_min_m, room.box_max_m)
        loss = moving_box_loss_db(verts[:, :, :-1], verts[:, :, 1:], moving).sum(axis=-1)
        g_img = g_img * (10 ** (-loss / 20))[:, None, :]
    return dist / C_M_S, g_img


def _scatterer_paths(
    room: Room, dot: Dot, rx: np.ndarray, r_vec: np.ndarray, fc_hz: float, blocking: bool, moving: tuple
) -> tuple[np.ndarray, np.ndarray]:
    """One Dot's single-bounce scatterer paths: delays ``[L, S]`` s and gains ``[L, n_dot_ports, S]``."""
    lam = C_M_S / fc_hz
    sc = room.scatterers
    L = len(rx)
    t_vec = _pol_vector(np.asarray(dot.polarization_deg))  # [n_dot_ports, 2]
    d1 = np.linalg.norm(sc.position_m - dot.position_m, axis=-1)  # [S]
    d2 = np.linalg.norm(rx[:, None, :] - sc.position_m[None], axis=-1)  # [L, S]
    dep_z = (sc.position_m[:, 2] - dot.position_m[2]) / d1
    amp = lam / (4 * np.pi) * sc.amplitude_m * dot_pattern(dep_z, dot.front_to_back_db) / (d1 * d2)
    if blocking and room.obstacles:
        leg1 = segment_loss_db(dot.position_m[None], sc.position_m, room.obstacles, fc_hz)  # [S]
        leg2 = segment_loss_db(
            np.broadcast_to(sc.position_m[None], (L, *sc.position_m.shape)),
            np.broadcast_to(rx[:, None, :], (L, *sc.position_m.shape)),
            room.obstacles,
            fc_hz,
        )
        amp = amp * 10 ** (-(leg1[None] + leg2) / 20)
    if moving:
        shape = (L, *sc.position_m.shape)
        leg1 = moving_box_loss_db(
            np.broadcast_to(dot.position_m, shape), np.broadcast_to(sc.position_m, shape), moving
        )
        leg2 = moving_box_loss_db(
            np.broadcast_to(sc.position_m, shape), np.broadcast_to(rx[:, None], shape), moving
        )
        amp = amp * 10 ** (-(leg1 + leg2) / 20)
    pol = np.einsum("a,sab,pb->ps", r_vec, sc.jones, t_vec)  # [n_dot_ports, S]
    return (d1 + d2) / C_M_S, amp[:, None, :] * pol[None]


def _uniform_runs(f: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` covering ``f`` with maximal runs of constant step (greedy, left to right)."""
    runs, lo, n = [], 0, len(f)
    while lo < n:
        hi = min(lo + 2, n)
        if hi - lo == 2:
            step = f[lo + 1] - f[lo]
            while hi < n and np.isclose(f[hi] - f[hi - 1], step, rtol=1e-9, atol=1e-6):
                hi += 1
        runs.append((lo, hi))
        lo = hi
    return runs


def _cfr_dot(g: np.ndarray, tau: np.ndarray, f: np.ndarray, dtype) -> np.ndarray:
    """``[L, P, K] = sum_n g[L, P, n] exp(-j 2 pi f[K] tau[L, n])`` with few exponentials.

    On each uniform run ``f = f0 + step (n2 a + b)`` of the frequencies the phase factorizes,
    ``exp(-j 2 pi (f0 + step n2 a) tau) exp(-j 2 pi step b tau)``, so the sum over paths is one batched
    matrix product ``(g * A)[L, P n1, n] @ B[L, n, n2]`` and needs ``~2 sqrt(K)`` exponentials per path
    instead of ``K``. Phases are formed in float64 (``f_c tau`` is hundreds of cycles), products in ``dtype``.
    """
    L, P, _ = g.shape
    out = np.empty((L, P, len(f)), dtype=dtype)
    w = -2 * np.pi * tau[..., None]  # [L, n, 1]
    for lo, hi in _uniform_runs(f):
        n = hi - lo
        if n < 8:
            e = np.exp(1j * w * f[lo:hi]).astype(dtype)  # [L, n, K]
            out[..., lo:hi] = np.matmul(g, e)
            continue
        step = (f[hi - 1] - f[lo]) / (n - 1)
        n2 = int(np.ceil(np.sqrt(n)))
        n1 = -(-n // n2)
        a = np.exp(1j * w * (f[lo] + step * n2 * np.arange(n1))).astype(dtype)  # [L, n, n1]
        b = np.exp(1j * w * (step * np.arange(n2))).astype(dtype)  # [L, n, n2]
        ga = (g[:, :, None, :] * np.swapaxes(a, 1, 2)[:, None, :, :]).reshape(L, P * n1, -1)
        out[..., lo:hi] = np.matmul(ga, b).reshape(L, P, n1 * n2)[..., :n]
    return out


def single_thread_blas() -> contextlib.AbstractContextManager:
    """A context in which BLAS runs on one thread.

    The products here are small and batched; on a shared machine OpenBLAS's threads cost 10-20x more CPU
    than they save (measured: a [8, 30, 497] x [8, 497, 15] complex64 matmul took 12 ms of CPU with the
    default threads, 0.7 ms with one).
    """
    return threadpool_limits(1, user_api="blas")


def cfr(paths: Paths, f_offset_hz: np.ndarray, *, dtype=np.complex64) -> np.ndarray:
    """Channel frequency response ``H_p(f_k) = sum_i a_{p,i} exp(-j 2 pi (f_c + f_k) tau_i)``.

    Args:
        paths: the paths to ``L`` positions.
        f_offset_hz: ``[K]`` subcarrier offsets from the carrier in Hz.
        dtype: complex dtype of the result.

    Returns:
        ``[L, n_ports, K]`` complex response. Only each port's own Dot's paths are summed.
    """
    f = paths.fc_hz + np.asarray(f_offset_hz, dtype=np.float64)
    L = paths.n_positions
    n_ports = paths.gain.shape[1]
    out = np.empty((L, n_ports, len(f)), dtype=dtype)
    with single_thread_blas():
        for di in np.unique(paths.port_dot):
            sel = paths.path_dot == di
            ports = np.flatnonzero(paths.port_dot == di)
            tau = paths.delay_s[:, sel]  # [L, n]
            g = paths.gain[:, ports][:, :, sel].astype(dtype)  # [L, n_dp, n]
            for lo in range(0, L, 8):  # bound the temporaries
                hi = min(L, lo + 8)
                out[lo:hi, ports] = _cfr_dot(g[lo:hi], tau[lo:hi], f, dtype)
    return out


def cfr_exact(paths: Paths, f_offset_hz: np.ndarray) -> np.ndarray:
    """:func:`cfr` the obvious way, one complex128 exponential per path and frequency (the reference)."""
    f = paths.fc_hz + np.asarray(f_offset_hz, dtype=np.float64)
    e = np.exp(-2j * np.pi * paths.delay_s[:, :, None] * f[None, None, :])
    with single_thread_blas():
        return np.einsum("lpn,lnk->lpk", paths.gain, e)


def power_delay(paths: Paths, port: int) -> tuple[np.ndarray, np.ndarray]:
    """``(delay_s [L, n], power [L, n])`` of the paths of one port (its own Dot's paths only)."""
    sel = paths.path_dot == paths.port_dot[port]
    return paths.delay_s[:, sel], np.abs(paths.gain[:, port, sel]) ** 2


def delay_spread_s(paths: Paths, port: int = 0) -> np.ndarray:
    """``[L]`` RMS delay spread (power-weighted second central moment of the delays) for one port."""
    tau, p = power_delay(paths, port)
    w = p / p.sum(axis=1, keepdims=True)
    mean = (w * tau).sum(axis=1)
    return np.sqrt(np.maximum((w * tau**2).sum(axis=1) - mean**2, 0.0))


def k_factor_db(paths: Paths, port: int = 0) -> np.ndarray:
    """``[L]`` Ricean K-factor: direct-path power over the power of all other paths, in dB, for one port."""
    sel = paths.path_dot == paths.port_dot[port]
    p = np.abs(paths.gain[:, port, sel]) ** 2
    los = paths.is_los[sel]
    return 10 * np.log10(p[:, los].sum(axis=1) / p[:, ~los].sum(axis=1))
