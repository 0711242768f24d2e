"""Every public numeric entry point refuses to run in float32 (x64 off), with the line to add.

Run in a subprocess: this test session has x64 on (tests/conftest.py), and JAX's mode is global.
"""

import os
import subprocess
import sys

SCRIPT = r"""
import numpy as np
import jaxcalli as jc
from jaxcalli.errors import PrecisionError

pts = np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.005], [0.3, 0.1, -0.005], [0.3, 0.1, 0.05]])
t = np.array([0.0, 1.5, 5.0, 6.5])
prob = jc.MinJerkProblem(waypoints=pts, times=t, weights=np.ones(4), w_g=1e-4)
calls = {
    "make_problem": lambda: jc.make_problem(pts, t),
    "min_jerk_spline": lambda: jc.min_jerk_spline(prob, 8),
    "solve_min_jerk": lambda: jc.solve_min_jerk(pts, t),
    "plan_waypoints": lambda: jc.plan_waypoints(pts, t),
    "segment_cost": lambda: jc.segment_cost(prob, np.diff(t), 8),
    "segment_cost_grad": lambda: jc.segment_cost_grad(prob, np.diff(t), 8),
    "resegment": lambda: jc.resegment(prob, 8),
    "plan_batch": lambda: jc.plan_batch([prob], [8]),
    "plan_character": lambda: jc.plan_character("一"),
    "plan_characters": lambda: jc.plan_characters(["一"]),
}
for name, call in calls.items():
    try:
        call()
        print(name, "ran")
    except PrecisionError as e:
        print(name, "refused" if "jax_enable_x64" in str(e) else f"refused without the hint: {e}")
    except Exception as e:
        print(name, f"other error {type(e).__name__}: {e}")
"""


def test_every_public_entry_point_refuses_float32():
    env = {**os.environ, "JAX_ENABLE_X64": "0", "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in proc.stdout.strip().splitlines())
    assert len(lines) == 10, proc.stdout
    assert all(v == "refused" for v in lines.values()), proc.stdout
