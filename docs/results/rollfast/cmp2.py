"""cmpsum without the keys that name the overrides (the same run, reached by --set or default)"""
import json, sys
def load(p):
    d = json.loads(open(p).read().strip().splitlines()[-1])
    return {k: v for k, v in d.items() if not any(t in k for t in ("_us", "wall", "timing", "realtime", "elapsed", "seconds_per")) and k not in ("overrides", "scenario_overridden")}
a, b = load(sys.argv[1]), load(sys.argv[2])
diff = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
print("same" if not diff else "DIFF " + " ".join(f"{k}: {a.get(k)} vs {b.get(k)}" for k in diff[:8]))
