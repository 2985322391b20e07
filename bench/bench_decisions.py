"""Decision steps per second of the whole decision loop on one core.

The whole loop: sensing (with the domain's noise), matching, bids, selection, trace
recording, world step and profit-sharing credit, as the learning module runs it. Plans of
random legal rules, sizes 32 and 128, beside the bare loop of ``samuel.run.bareloop``.
``samuel bench`` reports this and more.
Usage: ``python bench/bench_decisions.py [--domain auv] [--repeats 5] [--json]``.
"""

from __future__ import annotations

import argparse
import json

from samuel import domains
from samuel.run.bareloop import bare_rate
from samuel.run.bench import decision_rate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", default="auv")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    domain = domains.make(args.domain)
    bare = bare_rate(repeats=args.repeats)
    results = {n: decision_rate(domain, n, repeats=args.repeats) for n in (32, 128)}
    if args.json:
        print(json.dumps({"domain": args.domain, "bare_loop": bare,
                          "decision_steps_per_second": results}))
    else:
        print(f"bare compiled loop: {bare['median']:,.0f} decision steps/s")
        for n, r in results.items():
            print(f"{args.domain}: {n:>3} rules  {r['median']:,.0f} decision steps/s "
                  f"(median of {args.repeats}; {r['median'] / bare['median']:.0%} of the bare "
                  f"loop's)")


if __name__ == "__main__":
    main()
