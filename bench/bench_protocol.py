"""Wall time of ``samuel reproduce table1`` (a small protocol) with 1 worker and with 2.

``samuel bench``'s ``speedup_2_workers`` times one generation of one run, where the
workers share a population and the main process's share of the generation (pickling
plans, statistics, crossover) caps the gain. Table 1 runs its independent runs in parallel
instead, one run a worker, so this is the speed-up of the main job itself, start-up
included (``samuel bench``'s ``speedup_protocol`` measures it in one process, with warm
workers). Each round runs both, back to back, in
fresh processes (numba caches warm), so the machine's drift hits both alike; the result
is the median of the rounds' ratios.
Usage: ``python bench/bench_protocol.py [--rounds 3] [--runs 2] [--generations 20] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time


def protocol_seconds(workers: int, runs: int, generations: int, out: str) -> float:
    cmd = [sys.executable, "-m", "samuel.cli", "reproduce", "table1", "--runs", str(runs),
           "--generations", str(generations), "--workers", str(workers), "--out", out,
           "--quiet"]
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=2)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    one, two = [], []
    with tempfile.TemporaryDirectory() as tmp:
        protocol_seconds(1, 1, 1, f"{tmp}/warm")  # fill the numba caches
        for k in range(args.rounds):
            one.append(protocol_seconds(1, args.runs, args.generations, f"{tmp}/a{k}"))
            two.append(protocol_seconds(2, args.runs, args.generations, f"{tmp}/b{k}"))
    ratios = [a / b for a, b in zip(one, two, strict=True)]
    result = {"runs": args.runs, "generations": args.generations,
              "seconds_1": [round(x, 2) for x in one], "seconds_2": [round(x, 2) for x in two],
              "ratios": [round(r, 3) for r in ratios], "median": statistics.median(ratios)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"samuel reproduce table1 --runs {args.runs} --generations {args.generations}: "
              f"1 worker {statistics.median(one):.1f} s, 2 workers "
              f"{statistics.median(two):.1f} s (medians of {args.rounds}); speed-up "
              f"{result['median']:.2f} (median of the rounds' ratios {result['ratios']})")


if __name__ == "__main__":
    main()
