"""Layout of the model's arrays: coordinates, constraints, driver and parameter slots.

Kept apart from the symbolic constraint library (constraints.py, sympy), so the run-time modules
read these numbers without importing sympy; sympy is needed only to regenerate _gen_model*.py.
"""

from __future__ import annotations

N_BODIES = 3
N_Q = 6 * N_BODIES
N_C = 17
# Driver slots (time laws, one value each; constants have zero derivatives)
D_SKI_HEADING, D_SKI_ROLL, D_SKI_PITCH, D_LINE_OFFSET, D_HEIGHT = 0, 1, 2, 3, 4
D_LEG_HEADING, D_LEG_ROLL, D_LEG_PITCH, D_LAST = 5, 6, 7, 8
N_DRIVERS = 9
# Parameter slots: body-frame points and the terrain grade
P_ANKLE_ON_SKI, P_ANKLE_ON_SHANK, P_KNEE_ON_SHANK, P_KNEE_ON_THIGH, P_GRADE = 0, 3, 6, 9, 12
N_PARAMS = 13
