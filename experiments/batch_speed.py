"""Four characters (一马当先, the airshow's four UAVs) in one batched call vs one, vs a loop of four.

    python experiments/batch_speed.py [--text 一马当先] [--host-devices 2] [--quick] [--out DIR]

Complete plans (re-segmentation with fixed total time, then the final solve), warm, best of the
repeats. Also: the cold first call, and whether a second set of characters of other sizes
compiles again. Writes experiments/results/batch_speed.md (batch_speed_<n>dev.md with
--host-devices n).
"""

from __future__ import annotations

import argparse
import os
import sys

if "--host-devices" in sys.argv:  # must be set before JAX starts
    n = sys.argv[sys.argv.index("--host-devices") + 1]
    os.environ["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={n}"

import _common as c
import jax

import jaxcalli as jc
from jaxcalli import timing

PROGRAM_SECONDS = 0.25
"""A compilation longer than this is a batched program compiled again; shorter ones (milliseconds)
are eager operations on the new characters' shapes (their last time, their transfer)."""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--text", default="一马当先")
    ap.add_argument("--other", default="光成")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--host-devices", type=int, default=1, help="split the CPU into this many XLA devices")
    c.bench.add_output_args(ap, c.RESULTS, f"--text {c.QUICK_CHARACTER} --other {c.QUICK_CHARACTER} --repeats 1")
    args = ap.parse_args()
    if args.quick:
        args.text, args.other, args.repeats = c.QUICK_CHARACTER, c.QUICK_CHARACTER, 1
    if len(args.other) > len(args.text):
        ap.error("--other must not have more characters than --text (the second batch has the size of the first)")
    ex = [c.example(ch) for ch in args.text]
    problems, spans = [e[0] for e in ex], [e[1] for e in ex]
    opts = jc.TimingOptions()
    measure = c.bench.measure
    cold = c.bench.first_call(lambda: jc.plan_batch(problems, spans, options=opts))
    batch = measure(lambda: jc.plan_batch(problems, spans, options=opts), repeats=args.repeats)
    singles = []
    for ch, p, m in zip(args.text, problems, spans):
        best = measure(lambda: jc.plan_batch([p], [m], options=opts), repeats=args.repeats).best
        singles.append((ch, p.times.shape[0], m, best))

    def loop():
        out = []
        for p, m in zip(problems, spans):
            r = timing.resegment(p, m, opts)
            out.append(c.final_solve(timing.with_durations(p, r.durations), m))
        return out

    loop_best = measure(loop, repeats=args.repeats).best
    iters = [int(pl.timing.iterations) for pl in jc.plan_batch(problems, spans, options=opts)]
    other = [c.example(ch) for ch in args.other]
    sizes = [(e[0].times.shape[0], e[1]) for e in other]
    keep = len(problems) - len(other)  # the second batch has as many characters as the first
    with c.bench.count_compiles() as compiles:
        jc.plan_batch([e[0] for e in other] + problems[:keep], [e[1] for e in other] + spans[:keep], options=opts)
    recompiled = compiles.longer_than(PROGRAM_SECONDS)
    four = batch.best
    slowest = max(s[3] for s in singles)
    rows = [[f"{ch} alone (plan_batch of 1)", n, m, f"{t * 1e3:.1f}"] for ch, n, m, t in singles]
    rows.append([f"{args.text} in one plan_batch call", "-", "-", f"{four * 1e3:.1f} (median {batch.median * 1e3:.1f})"])
    rows.append([f"{args.text} as a Python loop of unbatched plans", "-", "-", f"{loop_best * 1e3:.1f}"])
    text = f"""# Batch: four characters in one call (issue 5)

`python experiments/batch_speed.py --text {args.text} --host-devices {args.host_devices}`; complete plans (re-segmentation, fixed total
time, then the final solve), warm, best of {args.repeats}. Target: one batched call for four
characters at most 1.5x the time of one character.

{c.bench.table(["plan", "waypoints", "spans", "time (ms)"], rows)}

- batch of four / slowest single: **{four / slowest:.2f}x**; / fastest single: {four / min(s[3] for s in singles):.2f}x;
  loop of four / batch: {loop_best / four:.2f}x.
- iterations per character in the batch: {iters} (the vmapped loop runs until the last one stops;
  the others are frozen by a select).
- cold first batched call (compile included): {cold:.1f} s.
- a second batch with {args.other} (waypoints, spans = {sizes}) compiled again: {recompiled} new program(s)
  ({"same buckets, reused" if recompiled == 0 else "a new bucket"}; XLA compilations over {PROGRAM_SECONDS:g} s: there were
  {compiles.count} in all, {sum(compiles.seconds):.2f} s).

Machine: {c.MACHINE}; {len(jax.local_devices())} local device(s).
"""
    name = "batch_speed.md" if args.host_devices == 1 else f"batch_speed_{args.host_devices}dev.md"
    c.write(c.bench.output_path(args, c.RESULTS), name, text)
    print(text)


if __name__ == "__main__":
    main()
