"""Per-robot figures of the alternating bench reports in DIR (ref-N.json, new-N.json):

    python3 docs/results/phasetime/summarize.py DIR
"""
import json, sys
import numpy as np
d = sys.argv[1]
rows = {}
for t in ('ref', 'new'):
    for r in (1, 2, 3):
        x = json.load(open(f'{d}/{t}-{r}.json'))
        for rob in ('biped', 'quadruped'):
            b = x[rob]; bd = b['breakdown_us']; q = x['qp'][rob]['solvers']
            row = rows.setdefault((t, rob), {k: [] for k in (
                'step', 'prof', 'learner', 'kern', 'l_ratio', 'qp', 'daqp', 'q_ratio', 'dc', 'qp_vs_c', 'src', 'stampns', 'load0', 'load1')})
            row['step'].append(b['control_step_us_median']); row['prof'].append(b['profiled_control_step_us_median'])
            row['learner'].append(bd['learner']); row['kern'].append(b['learner_kernel']['update_us'])
            row['l_ratio'].append(round(bd['learner'] / b['learner_kernel']['update_us'], 3))
            row['qp'].append(bd['qp_solve']); row['daqp'].append(q['daqp_direct']['median_us'])
            row['q_ratio'].append(round(bd['qp_solve'] / q['daqp_direct']['median_us'], 3))
            dc = q.get('daqp_compiled', {}).get('median_us')
            row['dc'].append(dc); row['qp_vs_c'].append(None if dc is None else round(bd['qp_solve'] / dc, 2))
            row['src'].append(b.get('breakdown_source')); row['stampns'].append(b.get('stamp_cost_ns'))
            row['load0'].append(x['machine'].get('load_average')); row['load1'].append(x['machine'].get('load_average_end'))
for (t, rob), row in rows.items():
    print(t, rob)
    for k, v in row.items():
        num = [a for a in v if isinstance(a, (int, float)) and not isinstance(a, bool)]
        med = f" median {np.median(num):.3g} range {min(num):.3g}-{max(num):.3g}" if len(num) == len(v) else ""
        print(f"   {k}: {v}{med}")
