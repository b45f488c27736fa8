"""A1 trotting at 0.5 m/s with 12 kg on its back: the baseline falls, the residual walks.

Run: python examples/03_quadruped_payload.py
"""

from resadapt.experiments.run import RunRequest, execute

for controller in ("nominal", "residual"):
    s = execute(RunRequest("quadruped", controller, "payload-12kg")).summary
    status = f"fell at {s['survived_s']:.2f} s" if s["fell"] else "walked 10 s"
    m = s["metrics"]
    print(f"{controller:>8}: {status}; vx error {m['mean_abs_vx_error']:.3f} m/s, "
          f"height error {m['mean_abs_height_error']:.4f} m, "
          f"peak torque {m['peak_torque']:.1f} N m")
