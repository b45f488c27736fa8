"""usage: cmpnpz.py a/series.npz b/series.npz -> same, or DIFF and the differing keys."""
import sys, numpy as np
a, b = np.load(sys.argv[1]), np.load(sys.argv[2])
bad = [k for k in sorted(set(a.files) | set(b.files)) if k not in a.files or k not in b.files or not np.array_equal(a[k], b[k], equal_nan=True)]
bad = [k for k in bad if "step_us" not in k and "wall" not in k]
print("same" if not bad else "DIFF " + " ".join(bad))
