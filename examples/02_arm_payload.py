"""The arm with an unknown 2 kg payload: nominal computed torque vs the online residual.

Run: python examples/02_arm_payload.py   (same as `resadapt run arm --scenario payload`)
"""

from resadapt.experiments.run import RunRequest, execute

for controller in ("nominal", "residual"):
    summary = execute(RunRequest("arm", controller, "payload", duration_s=5.0)).summary
    print(f"{controller:>8}: rms tracking error {summary['metrics']['rms_tracking_error']:.4f} rad,"
          f" rms torque {summary['metrics']['rms_torque']:.1f} N m")
