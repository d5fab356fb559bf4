"""Reference trajectories (SI units, m) with analytic derivatives to the third (the position
loop uses z_d and its first three derivatives: eq. 11, 15).

Section 4.1 (the ones ``eha tune`` trains on, commands/tune.py TRAIN_RUNS):

- vfs:  z_d(t) = 0.01 + 0.01 (sin(pi t - pi/2) + cos(pi t / 2))
- ramp: z_d(t) = 0.01 t

Held out (eha_common.registry.HELD_OUT_TRAJECTORIES: tuning never sees them; issue 19):

- multisine: z_d(t) = z0 + sum_i a_i (1 - cos(2 pi f_i t)), f_i = 0.5, 1.1, 2.3, 5 Hz,
  a_i = V / (2 pi f_i) (every component has the velocity amplitude V = 15 mm/s), so it
  starts at z0 = 5 mm with z_d' = 0 (z_d''(0) = 0.84 m/s^2, as vfs starts with 0.07) and
  stays in [5, 21] mm; |z_d'| <= 57 mm/s, |z_d''| <= 0.84 m/s^2, |z_d'''| <= 19 m/s^3;
- scurve: point-to-point moves between 5 and 30 mm, each a 7th-order smoothstep
  z0 + D (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7), s = (t - t_i) / T_i, whose velocity,
  acceleration and jerk are continuous and 0 at both ends, with dwells between them (a
  7.8 s cycle, repeated); |z_d'| <= 55 mm/s, |z_d''| <= 0.32 m/s^2, |z_d'''| <= 3.7 m/s^3.

Both stay inside the range vfs and ramp already cover (-10 to 300 mm) and ask the valve for
at most 57 mm/s x A = 2.3e-5 m^3/s, 2 % of its flow at 10 V and no load (ks u_max sqrt(Ps)).
"""

import math
import os
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from eha_plant.jit import SOURCE_CACHE


class Reference(NamedTuple):
    """z_d [m] and its first three derivatives at one time."""

    z_d: float
    z_d_dot: float
    z_d_ddot: float
    z_d_dddot: float


class Trajectory:
    name = 'base'

    def __call__(self, t: float) -> Reference:
        raise NotImplementedError


class VFS(Trajectory):
    name = 'vfs'

    def __init__(self, offset: float = 0.01, amplitude: float = 0.01) -> None:
        self.offset = offset
        self.amplitude = amplitude

    def __call__(self, t: float) -> Reference:
        a, w1, w2 = self.amplitude, math.pi, 0.5 * math.pi
        s1, c1 = math.sin(w1 * t - 0.5 * math.pi), math.cos(w1 * t - 0.5 * math.pi)
        s2, c2 = math.sin(w2 * t), math.cos(w2 * t)
        return Reference(
            self.offset + a * (s1 + c2),
            a * (w1 * c1 - w2 * s2),
            a * (-w1 ** 2 * s1 - w2 ** 2 * c2),
            a * (-w1 ** 3 * c1 + w2 ** 3 * s2),
        )


class Ramp(Trajectory):
    name = 'ramp'

    def __init__(self, slope: float = 0.01) -> None:
        self.slope = slope

    def __call__(self, t: float) -> Reference:
        return Reference(self.slope * t, self.slope, 0.0, 0.0)


class Multisine(Trajectory):
    """z0 + sum_i a_i (1 - cos(w_i t)), w_i = 2 pi f_i [rad/s], a_i = v_amp / w_i [m]: at rest
    at t = 0 (z_d = z0, z_d' = 0), every component with the velocity amplitude v_amp [m/s]."""

    name = 'multisine'

    def __init__(self, offset: float = 0.005,
                 frequencies: tuple[float, ...] = (0.5, 1.1, 2.3, 5.0),
                 v_amp: float = 0.015) -> None:
        self.offset = float(offset)
        self.omegas = tuple(2.0 * math.pi * float(f) for f in frequencies)
        self.amplitudes = tuple(float(v_amp) / w for w in self.omegas)

    def __call__(self, t: float) -> Reference:
        z, v, a, j = self.offset, 0.0, 0.0, 0.0
        for amp, w in zip(self.amplitudes, self.omegas, strict=True):
            s, c = math.sin(w * t), math.cos(w * t)
            z += amp * (1.0 - c)
            v += amp * w * s
            a += amp * w * w * c
            j -= amp * w * w * w * s
        return Reference(z, v, a, j)


def smoothstep7(s: float) -> tuple[float, float, float, float]:
    """(p, p', p'', p''') of p(s) = 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7 on [0, 1] (0 before,
    1 after): p(0) = 0, p(1) = 1, and p', p'', p''' vanish at both ends."""
    if s <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0, 0.0
    s2 = s * s
    s3 = s2 * s
    return (s2 * s2 * (35.0 - 84.0 * s + 70.0 * s2 - 20.0 * s3),
            s3 * (140.0 - 420.0 * s + 420.0 * s2 - 140.0 * s3),
            s2 * (420.0 - 1680.0 * s + 2100.0 * s2 - 840.0 * s3),
            s * (840.0 - 5040.0 * s + 8400.0 * s2 - 4200.0 * s3))


class SCurve(Trajectory):
    """Point-to-point moves: after ``first_dwell`` [s] at ``start`` [m], each (target [m],
    move time [s], dwell after it [s]) of ``moves`` in turn, each move a
    :func:`smoothstep7`. The last target is the start, so the cycle repeats."""

    name = 'scurve'

    def __init__(self, start: float = 0.005, first_dwell: float = 0.5,
                 moves: tuple[tuple[float, float, float], ...] = (
                     (0.025, 1.0, 1.0), (0.010, 0.6, 0.8), (0.030, 1.5, 0.5),
                     (0.005, 1.2, 1.2))) -> None:
        self.start = float(start)
        if abs(float(moves[-1][0]) - self.start) > 1e-15:
            raise ValueError('the last move of an S-curve must return to its start')
        # (t_begin [s], z_from [m], distance [m], move time [s])
        self.segments: list[tuple[float, float, float, float]] = []
        t, z = float(first_dwell), self.start
        for target, move, dwell in moves:
            if not (move > 0.0 and dwell >= 0.0):
                raise ValueError(f'S-curve move time must be > 0 and dwell >= 0, got '
                                 f'{move!r}, {dwell!r}')
            self.segments.append((t, z, float(target) - z, float(move)))
            t += float(move) + float(dwell)
            z = float(target)
        self.first_dwell, self.cycle = float(first_dwell), t - float(first_dwell)

    def __call__(self, t: float) -> Reference:
        if t > self.first_dwell:
            t = self.first_dwell + math.fmod(t - self.first_dwell, self.cycle)
        z = self.start
        for t_begin, z_from, dist, move in self.segments:
            if t < t_begin:
                break
            p, p1, p2, p3 = smoothstep7((t - t_begin) / move)
            z = z_from + dist * p
            if p < 1.0:
                return Reference(z, dist * p1 / move, dist * p2 / move ** 2,
                                 dist * p3 / move ** 3)
        return Reference(z, 0.0, 0.0, 0.0)


TRAJECTORIES: dict[str, type[Trajectory]] = {'vfs': VFS, 'ramp': Ramp, 'multisine': Multisine,
                                             'scurve': SCurve}


def make_trajectory(name: str) -> Trajectory:
    try:
        return TRAJECTORIES[name]()
    except KeyError:
        raise ValueError(f'unknown trajectory {name!r} (choose from {sorted(TRAJECTORIES)})') \
            from None


def motionless_error(trajectory: 'str | Trajectory', t: Iterable[float]) -> list[float]:
    """e(t) = z_d(0) - z_d(t) [m] at the times ``t`` [s]: the error of a piston that never
    leaves its start, the do-nothing reference of every comparison table."""
    traj = make_trajectory(trajectory) if isinstance(trajectory, str) else trajectory
    z0 = traj(0.0).z_d
    return [z0 - traj(float(x)).z_d for x in t]


@lru_cache(maxsize=8)
def reference_table(name: str, n: int, ts: float) -> npt.NDArray[np.float64]:
    """(n, 4) z_d and its first three derivatives [m, m/s, m/s^2, m/s^3] at t_k = k Ts, by
    the trajectory ``name`` (read only: a sweep's runs share it; the position loop's output
    /eha/reference computed up front for the jitted closed loop). Computed once per source
    state (30 s: 0.06-0.1 s of Python) and kept beside the kernels in
    ``eha_plant.jit.SOURCE_CACHE``, whose name changes with this file."""
    path = None
    if SOURCE_CACHE is not None:
        path = Path(SOURCE_CACHE) / f'reference-{name}-{n}-{float(ts).hex()}.npy'
        try:
            ref: npt.NDArray[np.float64] = np.load(path, allow_pickle=False)
            if ref.shape == (n, 4) and ref.dtype == np.float64:
                ref.setflags(write=False)
                return ref
        except (OSError, ValueError):
            pass
    trajectory = make_trajectory(name)
    ref = np.array([tuple(trajectory(k * ts)) for k in range(n)], dtype=float).reshape(n, 4)
    ref.setflags(write=False)
    if path is not None:
        tmp = path.with_name(f'{path.name}.{os.getpid()}.tmp')
        try:
            with open(tmp, 'wb') as f:
                np.save(f, ref, allow_pickle=False)
            os.replace(tmp, path)           # whole or absent for a concurrent reader
        except OSError:
            tmp.unlink(missing_ok=True)
    return ref
