"""QP solvers side by side on QPs recorded from closed-loop runs.

    python benchmarks/qp_solvers.py [--quick]

Prints one line per robot and solver (median / p99 solve time [us], failures, agreement with
DAQP) and the in-loop solver call, then the JSON of ``resadapt.experiments.bench.bench_qp``.
"""

from __future__ import annotations

import json
import sys

from resadapt.experiments.bench import bench_qp


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    result = bench_qp(quick="--quick" in args)
    for family, table in result.items():
        print(f"{family}: {table['n_problems']} QPs, {table['n_variables']} variables, "
              f"{table['n_constraint_rows']} constraint rows; in the loop DAQP takes "
              f"{table['in_loop_solve_us_median']} us")
        for name, row in table["solvers"].items():
            print(f"  {name:<20} median {row['median_us']:8.2f} us  p99 {row['p99_us']:8.2f} us"
                  f"  x{row['vs_daqp_direct']:<6} failures {row['failures']:<4}"
                  f" |dx| {row['max_abs_diff_vs_daqp']:.2g}  viol {row['max_violation']:.2g}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
