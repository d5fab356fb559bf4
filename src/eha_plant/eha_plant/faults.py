"""Actuator and sensor faults as plant stages (eha_plant.stages); the registry of fault types
is ``eha_common.registry.FAULT_TYPES``. The internal-leakage fault (eq. 5-6) acts inside the
integrator (``eha_plant.fault.LeakageFault``) and has no stage."""


def actuator_stages(values, ts):
    return []


def sensor_stages(values, ts):
    return []
