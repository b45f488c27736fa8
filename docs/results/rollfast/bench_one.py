"""one process: the A1's closed-loop control step (resadapt.experiments.bench.control_step.bench_robot)"""
import json, sys
from resadapt.experiments.bench.control_step import bench_robot
over = dict(kv.split("=", 1) for kv in sys.argv[1:])
r = bench_robot("quadruped", 5.0, repeats=3, overrides=over)
print(json.dumps({"median": r["control_step_us_median"], "p99": r["control_step_us_p99"],
                  "scenario": r["scenario"], "learner_us": (r["breakdown_us"] or {}).get("learner")}))
