"""ROS parameter rows of the plant's physical parameters (Table 1 + C0), ``plant.*``.

The plant node simulates with them; the observers and loops use them as their nominal model.
"""

from eha_common.params import ParamSpec

from eha_plant.parameters import PlantParameters

_T1 = PlantParameters()

#: The plant's physical parameters (Table 1 + C0). The plant node simulates with them; the
#: observers and loops use them as their nominal model (one YAML entry serves all nodes).
PLANT_MODEL_PARAMS = (
    ParamSpec('plant.beta_e', _T1.beta_e, 'Effective bulk modulus beta_e [Pa] (Table 1).',
              min=1e6, max=1e11),
    ParamSpec('plant.ks', _T1.ks, 'Valve flow gain ks [m^3/s/V/Pa^0.5] (Table 1).',
              min=1e-12, max=1e-4),
    ParamSpec('plant.kb', _T1.kb, 'Viscous damping kb [N s/m] (Table 1).', min=1e-6, max=1e7),
    ParamSpec('plant.m', _T1.m, 'Moving mass m [kg] (Table 1).', min=1e-3, max=1e5),
    ParamSpec('plant.A', _T1.A, 'Piston area A [m^2] (Table 1).', min=1e-6, max=1.0),
    ParamSpec('plant.Ps', _T1.Ps, 'Supply pressure Ps [Pa] (Table 1).', min=1e5, max=1e9),
    ParamSpec('plant.Vc', _T1.Vc, 'Control volume Vc [m^3] (Table 1).', min=1e-8, max=1.0),
    ParamSpec('plant.Pr', _T1.Pr, 'Return pressure Pr [Pa] (Table 1; eq. 2 does not use it).',
              min=1.0, max=1e8),
    ParamSpec('plant.C0', _T1.C0, 'Nominal internal leakage C0 [m^3/(s Pa)].',
              min=1e-20, max=1e-6),
)


def plant_parameters(values):
    """PlantParameters from the ``plant.*`` entries of a parameter dict (validated)."""
    return PlantParameters(**{k.split('.', 1)[1]: v for k, v in values.items()
                              if k.startswith('plant.')}).validate()
