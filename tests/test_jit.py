"""The decision loop's numba options (``samuel.cps.jit``) and the guards they rely on."""

from __future__ import annotations

import numpy as np

from samuel.cps import decide, rng
from samuel.cps.jit import DECORATOR, JIT
from samuel.cps.runner import episode_kernel
from samuel.domains import auv as A
from samuel.domains import dogfight, evasion, make, reach, tracking


def test_the_loop_is_compiled_with_the_shared_options():
    """Kernel, CPS step, generator and world models leave out numba's zero tests."""
    assert JIT["error_model"] == "numpy" and "error_model='numpy'" in DECORATOR
    kernel = episode_kernel(A.AUVDomain.world_module)
    for fn in (kernel, decide.decide, decide.select_setting, decide.credit, rng.uniform,
               rng.normal, A.world_sense, A.world_step, A.world_payoff, A._sonar_return):
        assert fn.targetoptions.get("error_model") == "numpy", fn
    for world in (dogfight, evasion, reach, tracking):
        for name in ("world_reset", "world_sense", "world_step", "world_payoff"):
            assert getattr(world, name).targetoptions.get("error_model") == "numpy", name


def test_degenerate_places_give_legal_readings():
    """Without zero tests a division by zero would pass silently as inf or nan: the AUV
    on a mine's centre (sonar distance 0) and on the goal (range 0) still read legal
    values, on exact and on noisy sensors."""
    for noise in (0.0, 1.0):
        dom = make("auv", mines=2, noise=noise)
        p = dom.params()
        limits = np.array([s.n_values for s in dom.sensors])
        st = np.zeros(dom.state_size)
        r = rng.episode_states(rng.episode_seeds(5, 0, 0, 1))[0].copy()
        A.world_reset(p, st, r)
        st[A.S_X], st[A.S_Y] = 0.0, 500.0
        st[A.S_MINES], st[A.S_MINES + 1] = 0.0, 500.0  # a mine under the AUV
        st[A.S_GX] = st[A.S_GEX] = 0.0
        st[A.S_GY] = st[A.S_GEY] = 500.0  # and the goal there too
        readings = np.full(len(dom.sensors), -1, dtype=np.int64)
        for _ in range(50):
            A.world_sense(p, st, r, readings)
            assert np.all(readings >= 0) and np.all(readings < limits), readings
        if noise == 0.0:
            assert readings[A.R_RANGE] == 0
            assert readings[A.R_SONAR + A.N_CELLS // 2] == 0  # the centre cell, range 0
        status = A.world_step(p, st, np.array([6, 4], dtype=np.int64), r)
        assert np.isfinite(A.world_payoff(p, st, status))
