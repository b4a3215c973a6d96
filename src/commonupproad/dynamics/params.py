"""Official CommonRoad vehicle parameters (commonroad-vehicle-models) and the KS input box."""
from __future__ import annotations

import copy
from functools import lru_cache

from vehiclemodels.vehicle_parameters import setup_vehicle_parameters


@lru_cache(maxsize=None)
def _read(vehicle_id: int):
    return setup_vehicle_parameters(vehicle_id=vehicle_id)  # parses a YAML file: ~45 ms a call


def official_parameters(vehicle_id: int):
    """The raw ``vehiclemodels`` parameter object of CommonRoad vehicle ``vehicle_id``.

    Thin wrapper around ``vehiclemodels.vehicle_parameters.setup_vehicle_parameters``
    (1 FORD_ESCORT, 2 BMW_320i, 3 VW_VANAGON, 4 TRUCK); its ``steering`` and
    ``longitudinal`` members hold the limits that CommonRoad's vehicle models and
    feasibility checker use.  This is the object ``vehicle_dynamics_ks`` expects
    as ``p``.  Read once per process; each call returns its own copy.
    """
    return copy.deepcopy(_read(int(vehicle_id)))


def ks_input_box(params) -> tuple[tuple[float, float], tuple[float, float]]:
    """The official KS input bounds ``((steering_rate_min, steering_rate_max), (-a_max, a_max))``.

    These are the drivability checker's ``VehicleDynamics.input_bounds``.  ``params``
    is a :class:`~commonupproad.scenario.task.VehicleParameters` or the raw object of
    :func:`official_parameters`.
    """
    if hasattr(params, "steering") and hasattr(params, "longitudinal"):
        rate_min, rate_max = params.steering.v_min, params.steering.v_max
        a_max = params.longitudinal.a_max
    else:
        rate_min, rate_max, a_max = params.steering_rate_min, params.steering_rate_max, params.a_max
    return (float(rate_min), float(rate_max)), (-float(a_max), float(a_max))
