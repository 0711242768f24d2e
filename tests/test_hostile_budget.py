"""The memory budget (docs/limits.md): the CLI in a subprocess under ``RLIMIT_AS`` = 3 GiB, on the
hostile cases and on the largest accepted inputs. Exit 2 with one line (or 0), never a traceback,
never killed. ``MALLOC_ARENA_MAX=2`` keeps glibc's per-thread arenas from making the address
space grow with the number of cores. No timings are asserted.

By default the largest accepted inputs are loaded (the part that grows with them); with
``JAXCALLI_BUDGET_FULL=1`` they are also planned, and the longest accepted flight is flown.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from jaxcalli.limits import MAX_FLIGHT_DURATION_S, MAX_POINTS

from .hostile import CASES, SECRET, check_rule, stroke_points, trajectory_dict, write_cases

BUDGET_BYTES = 3 * 2**30
ENV = {**os.environ, "MPLBACKEND": "Agg", "MALLOC_ARENA_MAX": "2", "JAX_PLATFORMS": "cpu"}
FULL = os.environ.get("JAXCALLI_BUDGET_FULL") == "1"

#: Runs ``jaxcalli.cli.main`` on each argument list of argv[1] (JSON) in one process; prints
#: [[exit code, stderr], ...] and the peak address space (VmPeak, kB).
DRIVER = """
import contextlib, io, json, sys
from jaxcalli import cli
out = []
for args in json.loads(sys.argv[1]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = cli.main(args)
    out.append([rc, err.getvalue()])
peak = [line.split()[1] for line in open("/proc/self/status") if line.startswith("VmPeak")]
print(json.dumps({"runs": out, "vm_peak_kb": int(peak[0]) if peak else None}))
"""


#: Sets the limit in the new interpreter before anything is imported, then runs argv[1:] as
#: ``python`` would: ``-m module ...`` or ``-c code ...`` (a ``preexec_fn`` would run Python
#: between fork and exec in a process whose JAX threads are running).
LAUNCHER = f"""
import resource, runpy, sys
resource.setrlimit(resource.RLIMIT_AS, ({BUDGET_BYTES}, {BUDGET_BYTES}))
flag, target, *rest = sys.argv[1:]
sys.argv = [target, *rest]
if flag == "-m":
    runpy.run_module(target, run_name="__main__", alter_sys=True)
else:
    exec(compile(target, "<budget>", "exec"), {{"__name__": "__main__"}})
"""


def _python(args, timeout=900) -> subprocess.CompletedProcess:
    """``python ARGS`` (``-m MODULE ...`` or ``-c CODE ...``) under the address-space limit."""
    return subprocess.run([sys.executable, "-c", LAUNCHER, *args], capture_output=True, text=True, env=ENV, timeout=timeout)


def _driver(runs) -> dict:
    r = _python(["-c", DRIVER, json.dumps(runs)])
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_hostile_cases_under_the_memory_budget(tmp_path):
    files = write_cases(tmp_path)
    runs = [[c.command, str(files[c.name]), "--out", str(tmp_path / "out"), "--no-plot", "-q"] for c in CASES]
    result = _driver(runs)
    for case, (rc, err) in zip(CASES, result["runs"]):
        check_rule(rc, err, case.name)
        assert rc == 2 and case.message in err and SECRET not in err, (case.name, err)
    assert result["vm_peak_kb"] * 1024 < BUDGET_BYTES


@pytest.mark.parametrize("case", ["deep.json", "far.trajectory.json"])
def test_the_jaxcalli_command_itself(case, tmp_path):
    """``python -m jaxcalli.cli`` as a user runs it: the issue's two internal errors (a recursion
    error, and 20 GiB asked for the ink board)."""
    files = write_cases(tmp_path)
    c = next(c for c in CASES if c.name == case)
    r = _python(["-m", "jaxcalli.cli", c.command, str(files[case]), "--out", str(tmp_path / "out"), "-q"])
    check_rule(r.returncode, r.stderr, case)
    assert r.returncode == 2 and c.message in r.stderr and r.stdout == ""


def _largest_inputs(folder: Path) -> list[Path]:
    """The largest accepted file of each format: MAX_POINTS points (a 4 MiB path for SVG)."""
    n = MAX_POINTS
    xs = [f"{1000 * i / (n - 1):.3f}" for i in range(n)]
    files = {
        "big.json": '{"frame": {"width": 1000, "height": 1000}, "strokes": [{"points": ['
        + ",".join(f"[{x},500]" for x in xs)
        + "]}]}",
        "big.mmah.json": '{"character": "一", "medians": [[' + ",".join(f"[{x},400]" for x in xs) + "]]}",
        "big.inkml": '<ink xmlns="http://www.w3.org/2003/InkML"><trace>' + ",".join(f"{x} 500" for x in xs) + "</trace></ink>",
        "big.svg": '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 1000 1000"><path stroke="#000" d="M0 500'
        + "".join(f" L{1000 * i / 380_000:.1f} 500" for i in range(1, 380_000))
        + '"/></svg>',
    }
    out = []
    for name, text in files.items():
        (folder / name).write_text(text, encoding="utf-8")
        out.append(folder / name)
    assert (folder / "big.svg").stat().st_size <= 4 * 2**20
    return out


def test_largest_accepted_inputs_load_under_the_budget(tmp_path):
    files = _largest_inputs(tmp_path)
    code = (
        "import sys; from jaxcalli.sources import load; "
        "print([sum(len(s.points) for c in load(f) for s in c.strokes) for f in sys.argv[1:]])"
    )
    r = _python(["-c", code, *map(str, files)])
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(r.stdout) == [MAX_POINTS, MAX_POINTS, MAX_POINTS, 380_000]


@pytest.mark.skipif(not FULL, reason="set JAXCALLI_BUDGET_FULL=1 (about 40 s)")
def test_largest_accepted_inputs_plan_and_the_longest_flight_under_the_budget(tmp_path):
    files = _largest_inputs(tmp_path)
    long = tmp_path / "long.trajectory.json"
    long.write_text(json.dumps(trajectory_dict(stroke_points(), MAX_FLIGHT_DURATION_S - 4.0)))  # with the hovers
    result = _driver(
        [
            ["plan", *map(str, files), "--out", str(tmp_path / "plans"), "--no-plot", "--no-resegment", "-q"],
            ["fly", str(long), "--out", str(tmp_path / "flight"), "--no-plot", "-q"],
        ]
    )
    for rc, err in result["runs"]:
        check_rule(rc, err)
        assert rc == 0, err
    assert len(list((tmp_path / "plans").glob("*.trajectory.json"))) == 4
    print(f"peak address space {result['vm_peak_kb'] / 2**20:.2f} GiB")
