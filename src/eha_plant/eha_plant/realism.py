"""Realistic sensing and actuation as plant stages (eha_plant.stages): none in the
canonical ``ideal`` profile."""


def actuator_stages(values, ts, rng):
    return []


def sensor_stages(values, ts, rng):
    return []
