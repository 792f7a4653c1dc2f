"""People walking through the room while the survey records: time-varying blockers of the paths.

The paper's survey of 3983 stops took two working days in an office in use (docs/reference.md §1 gives
the survey; the stops are ``[channel] recording_interval_s`` = 14.5 s apart): people crossed the room
between and during recordings. Each person is a box of :data:`BODY_SIZE_M` (TR 38.901 V17 §7.6.4.2,
blockage model B, models a human blocker as a 0.3 m wide, 1.7 m tall screen; the box adds a 0.3 m depth)
walking straight at ``speed_m_s`` and turning back at the room's walls (a billiard, so its position is
defined for any time and does not depend on chunking). A path segment through a person loses
``loss_db``: at 2 GHz a human body attenuates about 10 dB (an assumption standing for the 5-15 dB
measured for body shadowing at 2.4 GHz in the literature; the sensitivity table varies it). Each person's
start and direction come from ``SeedSequence([seed, 3])``.

People in an office in use mostly stay put: they sit at a desk, stand at a whiteboard or by a colleague,
and walk to somewhere else now and then. :class:`DwellingPeople` models that: each person walks straight
at ``speed_m_s`` to a spot drawn uniformly over the floor, stays there for an exponential time of mean
``dwell_s``, and walks on. The environment then changes on the scale of minutes rather than of the 0.3 s a
walker takes to cross a path, so recordings a few stops apart see the same people and recordings tens of
stops apart different ones. The mean dwell is an assumption (no public source gives the real office's);
the study ``python -m studies.twin_agreement`` varies it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: width, depth, height of a person's box: TR 38.901 §7.6.4.2 (0.3 m x 1.7 m screen) plus a body's depth
BODY_SIZE_M = np.array([0.3, 0.3, 1.7])
#: margin kept from the walls
WALL_MARGIN_M = 0.3


def floor_area(room) -> tuple[np.ndarray, np.ndarray]:
    """The ``(lo_m [2], hi_m [2])`` corners of the floor people move on: the room's, :data:`WALL_MARGIN_M`
    from its walls."""
    return room.box_min_m[:2] + WALL_MARGIN_M, room.box_max_m[:2] - WALL_MARGIN_M


@dataclass(frozen=True)
class People:
    """``n`` people walking through a room.

    Attributes:
        start_m: ``[n, 2]`` floor positions at time 0.
        velocity_m_s: ``[n, 2]`` walking velocity.
        lo_m, hi_m: ``[2]`` the floor area they walk in.
        loss_db: loss of a path segment through a person.
    """

    start_m: np.ndarray
    velocity_m_s: np.ndarray
    lo_m: np.ndarray
    hi_m: np.ndarray
    loss_db: float

    @classmethod
    def draw(cls, room, n: int, *, seed: int = 0, speed_m_s: float = 1.0, loss_db: float = 10.0) -> People:
        rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
        lo, hi = floor_area(room)
        ang = rng.uniform(0, 2 * np.pi, n)
        return cls(rng.uniform(lo, hi, (n, 2)), speed_m_s * np.c_[np.cos(ang), np.sin(ang)], lo, hi, loss_db)

    def positions(self, times_s: np.ndarray) -> np.ndarray:
        """``[L, n, 2]`` floor positions at ``times_s [L]`` (reflected at the walls)."""
        size = self.hi_m - self.lo_m
        u = np.mod(
            self.start_m[None] - self.lo_m + self.velocity_m_s[None] * np.asarray(times_s)[:, None, None],
            2 * size,
        )
        return self.lo_m + np.where(u <= size, u, 2 * size - u)

    def boxes(self, times_s: np.ndarray) -> tuple:
        """The people as per-position boxes for :func:`opencsi.twin.channel.paths.compute_paths`
        ``moving``."""
        return person_boxes(self.positions(times_s), self.loss_db)


def person_boxes(p: np.ndarray, loss_db: float) -> tuple:
    """Boxes ``(lo_m [L, 3], hi_m [L, 3], loss_db)``, one per person, of floor positions ``p [L, n, 2]``."""
    out = []
    for k in range(p.shape[1]):
        c = np.c_[p[:, k], np.full(len(p), BODY_SIZE_M[2] / 2)]
        out.append((c - BODY_SIZE_M / 2, c + BODY_SIZE_M / 2, loss_db))
    return tuple(out)


#: legs (a walk and the dwell after it) drawn at a time per person when a later time is asked for
_LEGS_PER_BLOCK = 256


class DwellingPeople:
    """``n`` people who walk from spot to spot and stay at each for an exponential time (see the module).

    Each person's legs come from its own stream ``SeedSequence([seed, 3, k])`` and are drawn in blocks as
    later times are asked for, so a position depends on the seed and the time only (not on chunking or on
    the order of the queries). At time 0 each person stands at its first spot for a residual dwell (the
    exponential law has no memory, so that is a dwell of the same law).
    """

    def __init__(
        self,
        lo_m,
        hi_m,
        loss_db: float,
        n: int,
        *,
        seed: int = 0,
        speed_m_s: float = 1.0,
        dwell_s: float = 120.0,
    ) -> None:
        if dwell_s <= 0 or speed_m_s <= 0:
            raise ValueError("dwelling people need dwell_s > 0 and speed_m_s > 0")
        self.lo_m, self.hi_m = np.asarray(lo_m, dtype=np.float64), np.asarray(hi_m, dtype=np.float64)
        self.loss_db, self.n = float(loss_db), int(n)
        self.speed_m_s, self.dwell_s = float(speed_m_s), float(dwell_s)
        self._rngs = [np.random.default_rng(np.random.SeedSequence([seed, 3, k])) for k in range(self.n)]
        # per person: spots [K + 1, 2] (leg k walks from spot k to spot k + 1), walk start / end times [K]
        self._spots = [r.uniform(self.lo_m, self.hi_m, (1, 2)) for r in self._rngs]
        self._walk_start_s = [np.zeros(0) for _ in range(self.n)]
        self._walk_end_s = [np.zeros(0) for _ in range(self.n)]

    @classmethod
    def draw(
        cls,
        room,
        n: int,
        *,
        seed: int = 0,
        speed_m_s: float = 1.0,
        loss_db: float = 10.0,
        dwell_s: float = 120.0,
    ) -> DwellingPeople:
        lo, hi = floor_area(room)
        return cls(lo, hi, loss_db, n, seed=seed, speed_m_s=speed_m_s, dwell_s=dwell_s)

    def _extend(self, k: int, until_s: float) -> None:
        """Draw person ``k``'s legs until one starts after ``until_s``."""
        rng = self._rngs[k]
        while not len(self._walk_start_s[k]) or self._walk_start_s[k][-1] <= until_s:
            dwell = rng.exponential(self.dwell_s, _LEGS_PER_BLOCK)
            to = rng.uniform(self.lo_m, self.hi_m, (_LEGS_PER_BLOCK, 2))
            spots = np.vstack([self._spots[k][-1:], to])
            walk_s = np.linalg.norm(np.diff(spots, axis=0), axis=1) / self.speed_m_s
            t_end = self._walk_end_s[k][-1] if len(self._walk_end_s[k]) else 0.0
            start = t_end + np.cumsum(dwell) + np.r_[0.0, np.cumsum(walk_s)[:-1]]
            self._walk_start_s[k] = np.r_[self._walk_start_s[k], start]
            self._walk_end_s[k] = np.r_[self._walk_end_s[k], start + walk_s]
            self._spots[k] = np.vstack([self._spots[k], to])

    def positions(self, times_s: np.ndarray) -> np.ndarray:
        t = np.asarray(times_s, dtype=np.float64)
        out = np.empty((len(t), self.n, 2))
        if not len(t):
            return out
        for k in range(self.n):
            self._extend(k, float(t.max()))
            ws, we, spots = self._walk_start_s[k], self._walk_end_s[k], self._spots[k]
            leg = (
                np.searchsorted(ws, t, side="right") - 1
            )  # the last walk begun (-1: still at the first spot)
            out[:, k] = spots[np.maximum(leg, 0)]
            on = leg >= 0
            frac = np.clip((t[on] - ws[leg[on]]) / np.maximum(we[leg[on]] - ws[leg[on]], 1e-12), 0.0, 1.0)
            out[on, k] = spots[leg[on]] + frac[:, None] * (spots[leg[on] + 1] - spots[leg[on]])
        return out

    def boxes(self, times_s: np.ndarray) -> tuple:
        """As :meth:`People.boxes`."""
        return person_boxes(self.positions(times_s), self.loss_db)
