"""RABBIT with every link twice as heavy as its CLF-QP believes (the paper's Fig. 3).

The nominal controller falls within a few steps; the online residual walks. Writes the
outputs-and-torques figure to biped_mass2x.png. Run: python examples/04_biped_mass2x.py
"""

from resadapt.experiments.run import RunRequest, execute
from resadapt.robots import get_robot

series = {}
for controller in ("nominal", "residual"):
    outcome = execute(RunRequest("biped", controller, "mass2x", duration_s=5.0))
    s, m = outcome.summary, outcome.summary["metrics"]
    status = f"fell at {s['survived_s']:.2f} s" if s["fell"] else f"walked {s['survived_s']:g} s"
    print(f"{controller:>8}: {status}; {m['steps']} steps, rms output error "
          f"{m['rms_output_error']:.4f} rad, rms torque {m['rms_torque']:.1f} N m")
    series[controller] = outcome.series

print("figure:", get_robot("biped").paper_figure(series, "biped_mass2x.png"))
