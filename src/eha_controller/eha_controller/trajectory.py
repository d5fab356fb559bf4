"""Reference trajectories of Section 4.1 (SI units, m) with analytic derivatives to the third.

vfs:  z_d(t) = 0.01 + 0.01 (sin(pi t - pi/2) + cos(pi t / 2))
ramp: z_d(t) = 0.01 t
"""

import math
from collections import namedtuple

Reference = namedtuple('Reference', 'z_d z_d_dot z_d_ddot z_d_dddot')


class Trajectory:
    name = 'base'

    def __call__(self, t):
        raise NotImplementedError


class VFS(Trajectory):
    name = 'vfs'

    def __init__(self, offset=0.01, amplitude=0.01):
        self.offset = offset
        self.amplitude = amplitude

    def __call__(self, t):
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

    def __init__(self, slope=0.01):
        self.slope = slope

    def __call__(self, t):
        return Reference(self.slope * t, self.slope, 0.0, 0.0)


TRAJECTORIES = {'vfs': VFS, 'ramp': Ramp}


def make_trajectory(name):
    try:
        return TRAJECTORIES[name]()
    except KeyError:
        raise ValueError(f'unknown trajectory {name!r} (choose from {sorted(TRAJECTORIES)})') \
            from None
