"""Batched-simulation throughput (same as ``dexforge bench sim``). Usage: python bench/bench_sim.py [--json]"""

from __future__ import annotations

import json
import sys

from dexforge.sim.bench import BenchConfig, format_table, machine, run

if __name__ == "__main__":
    rows = run(BenchConfig())
    if "--json" in sys.argv:
        print(json.dumps({"machine": machine(), "rows": rows}, indent=2))
    else:
        print(machine())
        print(format_table(rows))
