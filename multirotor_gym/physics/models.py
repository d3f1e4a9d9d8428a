"""Model 1 / 2 / 3 as switches of which terms are active.

The three models of the paper share one implementation; a model is a mask over
the rotor coefficients plus an on/off switch for the airframe wrench:

* ``model1`` (Eq. 31): every term; rotor inflow follows the linear model of
  Eq. 11 (Assumption 3).
* ``model2`` (Eq. 37): constant inflow nu = nu0 (Assumption 8). The terms that
  exist only because the inflow changes with rotor-plane airspeed v_x vanish:
  CHmux2, CTmux, CRmux2, CQmux, CQmu0mux, CQmuxmuz (Eq. 13 with C_nux = 0).
  CQmux2 stays: besides its inflow part it holds the profile-drag torque
  C_sigma cbar_d / (4 a) (Eq. 13d), which does not depend on the inflow model.
* ``model3``: Model 2 with the airframe lumped into the rotors (Assumption 9):
  X_a, Y_a, Z_a, L_a, M_a, N_a = 0.

Gyroscopic and spin-up terms (J_z, Eq. 25) are active in all three.
"""

from __future__ import annotations

import numpy as np

from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES

MODELS: tuple[str, ...] = ("model1", "model2", "model3")
DEFAULT_MODEL = "model1"

#: Coefficients switched off by Assumption 8 (constant inflow).
CONSTANT_INFLOW_OFF: frozenset[str] = frozenset({"CHmux2", "CTmux", "CRmux2", "CQmux", "CQmu0mux", "CQmuxmuz"})


def check_model(model: str) -> str:
    if model not in MODELS:
        raise ValueError(f"unknown model {model!r}; valid models: {list(MODELS)}")
    return model


def coefficient_mask(model: str) -> np.ndarray:
    """1.0 for each coefficient (in `COEFFICIENT_NAMES` order) active in ``model``."""
    check_model(model)
    off = CONSTANT_INFLOW_OFF if model in ("model2", "model3") else frozenset()
    return np.array([0.0 if n in off else 1.0 for n in COEFFICIENT_NAMES])


def airframe_active(model: str) -> bool:
    """Whether the airframe wrench (Assumption 5) is part of ``model``."""
    return check_model(model) != "model3"
