"""Python client of the rapidplan planning service: labelling (the reference checker) and planning
on numpy arrays.

    import numpy as np
    import rapidplan

    client = rapidplan.Client("127.0.0.1:50051")
    scene = rapidplan.convex_scene([rapidplan.sphere((2, 0, 0), 0.5)])
    rows = np.zeros((1000, rapidplan.COLUMNS))       # p0 v0 a0 alpha beta gamma (xyz), duration
    rows[:, 9:18] = np.random.default_rng(1).uniform(-5, 5, (1000, 9))
    rows[:, 18] = 1.5
    labels = client.label(rows, scene, rapidplan.limits(radius=0.2), ground_truth=True)
    print((labels["fast"] == rapidplan.FREE).mean())

Trajectory rows have COLUMNS = 19 float64 columns, the layout of the Label RPC (scenes/README.md):
initial position, velocity, acceleration, alpha, beta, gamma (x, y, z each), duration.
"""

from rapidplan.client import (  # noqa: F401
    COLLIDES,
    COLUMNS,
    FEASIBLE,
    FREE,
    INFEASIBLE,
    LABEL_DTYPE,
    NOT_CHECKED,
    UNDECIDED,
    Client,
    PlanResult,
    RapidplanError,
)
from rapidplan.scenes import (  # noqa: F401
    box,
    convex_scene,
    cylinder,
    depth_scene,
    limits,
    sphere,
)
from rapidplan.trajectories import evaluate, min_jerk, rows_from_trajectory  # noqa: F401
