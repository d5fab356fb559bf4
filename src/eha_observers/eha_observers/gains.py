"""The observers' gains and their parameter rows (``gains.kappa1``, ``gains.kappa2``).

Each observer owns its bandwidth: kappa1 [1/s] of the mismatched DO (eq. 13-14), kappa2 [1/s]
of the matched DO (eq. 20-21). Their defaults are those of Section 4.1; the closed loop's
gain set (eha_controller.gains.ControllerGains, which gain files and ``eha tune`` edit) takes
them from here. Pure data (no ROS).
"""

from eha_common.params import ParamSpec

#: Section 4.1 [1/s]
KAPPA1 = 60.0
KAPPA2 = 5.5

#: which block uses each observer gain (its node declares it; no other node does)
OWNER = {'kappa1': 'mismatched_observer', 'kappa2': 'matched_observer'}

_ROWS = {
    'kappa1': (KAPPA1, 'Mismatched observer gain kappa1 [1/s] (its bandwidth, eq. 13-14).'),
    'kappa2': (KAPPA2, 'Matched observer gain kappa2 [1/s] (its bandwidth, eq. 20-21).'),
}
#: the range every kappa is declared with [1/s]
RANGE = (1e-6, 1e5)


def gain_specs(block: str) -> tuple[ParamSpec, ...]:
    """The ``gains.*`` rows of observer ``block`` (its kappa)."""
    return tuple(ParamSpec(f'gains.{name}', default, text, min=RANGE[0], max=RANGE[1])
                 for name, (default, text) in _ROWS.items() if OWNER[name] == block)
