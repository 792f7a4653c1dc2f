"""``check_channel``: the contract of a channel model (:mod:`opencsi.twin.channel.model`).

A model turns antenna positions (and times) into per-port frequency responses; the LTE estimator layer
above it is shared. The checker builds nothing it is not given and runs a few small calls:

* ``room`` with a survey area inside it and Dots; ``n_ports`` (4: the estimator's ports); ``fc_hz``;
* ``frequency_response(positions [L, 3], offsets [K], times)``: shape ``[L, n_ports, K]``, complex,
  finite, no all-zero port;
* deterministic (the same call twice gives the same response, to float32 rounding: 1e-5 of the largest)
  and independent of how positions are batched (one at a time equals all at once);
* accepts ``times_s`` (``[L]`` seconds) and None;
* spatially continuous: 1 mm (lambda / 140 at 2.13 GHz) moves the response little;
* a position outside the room is a ``ValueError``;
* with ``paths()``: positive delays and one gain per port and path.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from opencsi.config import ChannelConfig
from opencsi.registry import make_channel_model
from opencsi.testing import ContractError, door

#: subcarrier offsets the checker asks for: a few pilots across the 18 MHz band (TS 36.211 numerology)
_OFFSETS_HZ = np.array([-9e6, -4.5e6, -45e3, 45e3, 4.5e6, 9e6])


def _fail(name: str, call: str, what: str) -> ContractError:
    return ContractError(f"channel model {name}: {call}: {what}")


def _build(model: str | type) -> Any:
    """A model from a spec (``"image-source"``, ``"file.py:Name"``) or a class, built on the default
    ``[channel]`` table's room as ``[channel] model`` builds it."""
    with door.spec_for("channel", model) as spec:
        return make_channel_model(ChannelConfig(model=spec))


def check_channel(model: Any, *, n_positions: int = 4, antenna_height_m: float = 0.15) -> None:
    """Raise :class:`~opencsi.testing.ContractError` naming the call and the value where ``model`` breaks
    the channel-model contract; return None when it keeps it.

    Args:
        model: a channel model: a spec or a class (built on the default room), or a built one
            (``opencsi.registry.make_channel_model(cfg)``).
        n_positions: survey positions tried.
        antenna_height_m: height of the positions above the floor.
    """
    model = door.build("channel", "check_channel", model, _build)
    name = type(model).__name__
    _check_members(model, name)
    pos = _positions(model.room, name, n_positions, antenna_height_m)
    call = f"frequency_response([{n_positions}, 3], [{len(_OFFSETS_HZ)}])"
    h = _check_response(model, name, call, pos)
    _check_repeatable(model, name, call, pos, h)
    _check_times(model, name, call, pos, h.shape)
    _check_continuous(model, name, call, pos, h)
    _check_outside(model, name)
    if hasattr(model, "paths"):
        _check_paths(model, name, pos)


def _check_members(model: Any, name: str) -> None:
    """A room with Radio Dots, 4 ports and a positive carrier."""
    room = getattr(model, "room", None)
    if room is None or not hasattr(room, "survey_min_m") or not hasattr(room, "contains"):
        raise _fail(name, "room", f"needs a opencsi.twin.channel.geometry.Room, got {room!r}")
    if not getattr(room, "dots", ()):
        raise _fail(name, "room.dots", "the room has no Radio Dots")
    n_ports = getattr(model, "n_ports", None)
    if n_ports != 4:
        raise _fail(name, "n_ports", f"the estimator layer has 4 antenna ports, got {n_ports!r}")
    fc = getattr(model, "fc_hz", None)
    if not isinstance(fc, (int, float)) or not fc > 0:
        raise _fail(name, "fc_hz", f"a positive carrier frequency in Hz, got {fc!r}")


def _positions(room: Any, name: str, n_positions: int, antenna_height_m: float) -> np.ndarray:
    """``[n, 3]`` seeded positions inside the survey area, at the antenna height (metres)."""
    lo, hi = np.asarray(room.survey_min_m, float), np.asarray(room.survey_max_m, float)
    rng = np.random.default_rng(0)
    xy = rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), (n_positions, 2))
    pos = np.c_[xy, np.full(n_positions, antenna_height_m)]
    if not room.contains(pos).all():
        raise _fail(name, "room", f"the survey area {lo.tolist()} .. {hi.tolist()} is not inside the room")
    return pos


def _check_response(model: Any, name: str, call: str, pos: np.ndarray) -> np.ndarray:
    """One call's response: ``[L, 4, K]``, complex, finite, no port all zero."""
    try:
        h = np.asarray(model.frequency_response(pos, _OFFSETS_HZ, None))
    except Exception as exc:  # noqa: BLE001 - any failure is the contract's
        raise _fail(name, call, f"raised {type(exc).__name__}: {exc}") from exc
    want = (len(pos), 4, len(_OFFSETS_HZ))
    if h.shape != want:
        raise _fail(name, call, f"shape {h.shape}, want {want}")
    if not np.iscomplexobj(h):
        raise _fail(name, call, f"dtype {h.dtype}, want complex")
    if not np.isfinite(h).all():
        raise _fail(name, call, "has non-finite values")
    dead = np.argwhere(np.all(h == 0, axis=-1))
    if len(dead):
        raise _fail(name, call, f"position {dead[0][0]}, port {dead[0][1]} is all zero")
    return h


def _check_repeatable(model: Any, name: str, call: str, pos: np.ndarray, h: np.ndarray) -> None:
    """The same answer a second time, and one position at a time."""
    again = np.asarray(model.frequency_response(pos, _OFFSETS_HZ, None))
    if not np.allclose(again, h, rtol=0, atol=1e-5 * np.abs(h).max()):  # float32 summation order aside
        raise _fail(name, call, "is not deterministic: a second call differs")
    one = np.concatenate(
        [np.asarray(model.frequency_response(pos[i : i + 1], _OFFSETS_HZ, None)) for i in range(len(pos))]
    )
    if not np.allclose(one, h, rtol=1e-4, atol=1e-4 * np.abs(h).max()):
        raise _fail(name, call, "depends on how positions are batched (one at a time differs)")


def _check_times(model: Any, name: str, call: str, pos: np.ndarray, want: tuple[int, ...]) -> None:
    """Times given: the same shape, finite."""
    try:
        ht = np.asarray(model.frequency_response(pos, _OFFSETS_HZ, np.arange(len(pos), dtype=float)))
    except Exception as exc:  # noqa: BLE001
        raise _fail(name, f"{call} with times_s", f"raised {type(exc).__name__}: {exc}") from exc
    if ht.shape != want or not np.isfinite(ht).all():
        raise _fail(name, f"{call} with times_s", f"shape {ht.shape} or non-finite values")


def _check_continuous(model: Any, name: str, call: str, pos: np.ndarray, h: np.ndarray) -> None:
    """1 mm apart, the responses correlate at least 0.9."""
    near = np.asarray(model.frequency_response(pos + np.array([1e-3, 0, 0]), _OFFSETS_HZ, None))
    a, b = h.reshape(len(pos), -1), near.reshape(len(pos), -1)
    rho = np.abs((a * b.conj()).sum(1)) / np.sqrt((np.abs(a) ** 2).sum(1) * (np.abs(b) ** 2).sum(1))
    if rho.min() < 0.9:
        raise _fail(
            name, call, f"not spatially continuous: 1 mm apart the responses correlate {rho.min():.2f}"
        )


def _check_outside(model: Any, name: str) -> None:
    """A position outside the room is a ``ValueError``."""
    outside = np.asarray(model.room.box_max_m, float) + 1.0
    try:
        model.frequency_response(outside[None], _OFFSETS_HZ, None)
    except ValueError:
        return
    except Exception as exc:  # noqa: BLE001
        raise _fail(
            name, "frequency_response(outside the room)", f"raised {type(exc).__name__}, want ValueError"
        ) from exc
    raise _fail(name, "frequency_response(outside the room)", f"accepted {outside.tolist()}")


def _check_paths(model: Any, name: str, pos: np.ndarray) -> None:
    """The optional ``paths``: positive delays ``[L, n_paths]``, gains ``[L, 4, n_paths]``."""
    n_positions = len(pos)
    paths = model.paths(pos)
    delay, gain = np.asarray(paths.delay_s), np.asarray(paths.gain)
    if delay.ndim != 2 or delay.shape[0] != n_positions or not (delay > 0).all():
        raise _fail(name, "paths", f"delay_s must be positive [L, n_paths], got shape {delay.shape}")
    if gain.shape != (n_positions, 4, delay.shape[1]):
        raise _fail(name, "paths", f"gain shape {gain.shape}, want {(n_positions, 4, delay.shape[1])}")
