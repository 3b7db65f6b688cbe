"""``symquad bench --target host``: closed-loop steps per second, in one run so the ratios
hold on a noisy machine: (i) Python loop + CasADi controller, (ii) Python loop + compiled
firmware controller, (iii) the C batch loop (plant and controller in C)."""
from __future__ import annotations

import time

import numpy as np

from . import closedloop as cl
from . import compiled
from . import laws as laws_mod
from . import params as params_mod
from . import sim


def run(params_path=None, gains_path=None, law: str = "afbs_quat", duration: float = 2.0,
        batch_vehicles: int = 200) -> dict:
    P = params_mod.load(params_path)
    G = laws_mod.load_gains(gains_path)
    rate = G.rate_hz
    steps = int(round(duration * rate))
    out = {"law": law, "rate_hz": rate, "plant_substeps": 3}
    t = time.perf_counter()
    cl.run(law, "regulate", duration, params=P, gains=G)
    out["python_casadi_steps_per_s"] = steps / (time.perf_counter() - t)
    ctl = compiled.load(law, params_path, gains_path)
    t = time.perf_counter()
    cl.run(law, "regulate", duration, params=P, gains=G, controller=ctl)
    out["python_compiled_steps_per_s"] = steps / (time.perf_counter() - t)
    x0 = np.tile(sim.initial_state(cl.INITIAL_ETA), (batch_vehicles, 1))
    ref = laws_mod.reference(law, (0.0, 0.0, 0.0))
    t = time.perf_counter()
    res = ctl.batch(x0, ref, steps, rate_hz=rate)
    out["batch_steps_per_s"] = batch_vehicles * steps / (time.perf_counter() - t)
    out["batch_vehicles"] = batch_vehicles
    out["batch_final_max_angle_rad"] = float(np.max(np.abs(
        [cl.att.quaternion_to_euler(x[6:10]) for x in res["x_final"]])))
    return out
