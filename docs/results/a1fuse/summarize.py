"""Per-robot figures of the alternating bench reports in DIR (ref-N.json, new-N.json):

    python3 docs/results/a1fuse/summarize.py DIR [ROUNDS]

Per tree and robot: the control step median per round, the profiled step, the breakdown's
learner and qp_solve with their ratios to the learner kernel's update_us and DAQP's direct
solve of the recorded QPs (both measured in the same report), the breakdown's source; then
the ratio new / ref of the step medians, round by round (each pair measured back to back).
"""
import json
import sys

import numpy as np

d = sys.argv[1]
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 3
reports = {(t, r): json.load(open(f"{d}/{t}-{r}.json")) for t in ("ref", "new")
           for r in range(1, rounds + 1)}
robots = [k for k in reports[("new", 1)] if isinstance(reports[("new", 1)][k], dict)
          and "control_step_us_median" in reports[("new", 1)][k]]


def stat(values):
    return f"median {np.median(values):.4g} (range {min(values):.4g}-{max(values):.4g})"


for rob in robots:
    for t in ("ref", "new"):
        rows: dict = {}
        for r in range(1, rounds + 1):
            x = reports[(t, r)]
            b = x[rob]
            bd = b.get("breakdown_us") or {}
            q = x.get("qp", {}).get(rob, {}).get("solvers", {})
            kern = (b.get("learner_kernel") or {}).get("update_us")
            daqp = q.get("daqp_direct", {}).get("median_us")
            rows.setdefault("step_us", []).append(b["control_step_us_median"])
            rows.setdefault("profiled_step_us", []).append(b["profiled_control_step_us_median"])
            for phase in ("learner", "qp_solve", "control"):
                if phase in bd:
                    rows.setdefault(f"breakdown.{phase}", []).append(bd[phase])
            if kern and "learner" in bd:
                rows.setdefault("learner / kernel update_us", []).append(bd["learner"] / kern)
            if daqp and "qp_solve" in bd:
                rows.setdefault("qp_solve / daqp_direct", []).append(bd["qp_solve"] / daqp)
            rows.setdefault("breakdown_source", []).append(b.get("breakdown_source"))
        print(f"{t} {rob}")
        for k, v in rows.items():
            num = all(isinstance(a, (int, float)) for a in v)
            shown = [round(a, 3) for a in v] if num else v
            print(f"   {k}: {shown}" + (f"  {stat(v)}" if num else ""))
    ratios = [reports[("new", r)][rob]["control_step_us_median"]
              / reports[("ref", r)][rob]["control_step_us_median"] for r in range(1, rounds + 1)]
    print(f"new / ref {rob} step, per round: {[round(a, 3) for a in ratios]}  {stat(ratios)}")
