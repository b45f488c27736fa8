"""Where a residual step's time goes: the fused kernel by part, hot; and the update in the loop.

    PYTHONPATH=TREE/src python benchmarks/learner_parts.py parts ROBOT [--set KEY=VALUE ...]
    PYTHONPATH=TREE/src python benchmarks/learner_parts.py paired ROBOT [--set KEY=VALUE ...]
    PYTHONPATH=TREE/src python benchmarks/learner_parts.py phase ROBOT [--set KEY=VALUE ...]

Both need the robot's residual to be one ``ResidualStep`` on a compiled window (the A1's
default is a split: pass ``--set roll_unit=0`` for its single window).

``parts``: records the ``update`` / ``hold`` calls of a 4 s run of the robot's bench scenario,
then replays the samples through the library's ``update_kernel`` and through copies of it
compiled with one part left out (label, innovation test, window, own fit, corrected model, gain
check), from a numba loop (no dispatch, caches warm); and the same samples through Python with
the caller's arrays filled in place (bound: one-argument call) and with the binding off (six
arrays). Thread CPU time, steps 300 on, median and min of 11 blocks [us per step]. Without a
part the trajectory differs a little, so a part's cost is approximate.

``paired``: in the real closed loop (4 s, bench scenario), a twin step gets the same calls as
the robot's own (``update``, ``hold``, ``permute_held_input``, ``restart_filter``, ``reset``),
the order alternating per step; the call made first meets the caches as the loop leaves them
(cold), the second finds the code warm (warm). Robot's step bound, twin's unbound. Median
[us] of ``update`` around each call (perf_counter), three runs.

``phase``: the ``learner`` phase of the profiled run (``--set profile=true``, 4 s, as ``resadapt
bench`` takes it), the step bound and with the binding off, runs alternated, four each [us].
"""

from __future__ import annotations

import argparse
import json
import time

import numba
import numpy as np

from resadapt.config import parse_set_arguments
from resadapt.experiments.run import RunRequest, execute
from resadapt.learning import _step_layout as L
from resadapt.learning._kernels import window_step
from resadapt.learning._layout import O_B, O_W
from resadapt.learning._step_kernels import (
    _OPTS,
    correct_model,
    innovation_test,
    label_sample,
    trust_fit,
    update_kernel,
)
from resadapt.robots import get_robot

CLOCK = time.thread_time
PARTS = ("label", "innov", "window", "trust", "correct", "check")


def _request(robot, overrides, duration):
    return RunRequest(robot=robot, controller="residual", scenario=get_robot(robot).bench_scenario,
                      overrides=overrides, duration_s=duration)


def fresh_step(robot, overrides):
    """A new residual step built as the robot builds it."""
    box = []

    def hook(built):
        box.append(built.residual)
        raise KeyboardInterrupt

    try:
        execute(_request(robot, overrides, 0.01), on_build=hook)
    except KeyboardInterrupt:
        pass
    return box[0]


def record(robot, overrides, duration=4.0):
    """Per control step: (event code, ydd, a_bar, b_bar, u) of the residual step's calls."""
    rows, state = [], {"pending": 0}

    def hook(built):
        r = built.residual
        update, hold = r.update, r.hold

        def spy_update(ydd, a_bar, b_bar, fresh=True, usable=True):
            have = ydd is not None
            code = L._EVENTS[fresh][usable][have][state["pending"]]
            state["pending"] = 0
            rows.append([code, np.zeros(r._d) if not have else np.array(ydd), a_bar.copy(),
                         b_bar.copy(), None])
            return update(ydd, a_bar, b_bar, fresh, usable)

        def spy_hold(u):
            rows[-1][4] = np.array(u)
            state["pending"] = 1
            return hold(u)

        r.update, r.hold = spy_update, spy_hold

    execute(_request(robot, overrides, duration), on_build=hook)
    rows = [x for x in rows if x[4] is not None]
    return tuple(np.array([x[i] for x in rows]) for i in (1, 2, 3, 4, 0))


def variant(m, d, r, leave_out=()):
    """``update_kernel``'s body with the parts in ``leave_out`` removed (measuring only)."""
    lay = L.workspace_layout(m, d, r)
    o_scale, o_u, o_a, o_b = lay["scale"], lay["u_held"], lay["a"], lay["b"]
    o_cov, o_label = lay["covariate"], lay["label"]
    o_slot_a, o_slot_b = lay["slot_a"], lay["slot_b"]
    o_wo, o_bo, o_v, o_l = lay["w_own"], lay["b_own"], lay["eig_v"], lay["eig_l"]
    o_ce, o_g, o_z, o_di = lay["c_eff"], lay["g"], lay["z"], lay["dinv"]
    o_in, o_is, o_cw = lay["innov"], lay["iscale"], lay["check_work"]
    n_cw, dm = 3 * max(d, m) ** 2, d * m
    label, innov, window, trust, correct, check = (p not in leave_out for p in PARTS)

    def update(ydd, a_bar, b_bar, ws, f, s):
        event = int(ws[L.P_EVENT])
        if (event & L.EV_HELD) != 0:
            ws[L.P_PARITY] = 1.0 - ws[L.P_PARITY]
            ws[L.P_HAVE_HELD] = 1.0
        fresh = (event & L.EV_FRESH) != 0
        spans_held = not (fresh and ws[L.P_PREV_FRESH] != 0.0)
        ws[L.P_PREV_FRESH] = 1.0 if fresh else 0.0
        ws[L.P_LEARNED_NOW] = 0.0
        ws[L.P_GATED_NOW] = 0.0
        held = int(ws[L.P_PARITY])
        oha, ohb = o_slot_a[held], o_slot_b[held]
        ofa, ofb = o_slot_a[1 - held], o_slot_b[1 - held]
        p = ws[:L.P_SIZE]
        u_held = ws[o_u:o_u + m]
        if ws[L.P_OWN_FIT] != 0.0:
            w_use, b_use = ws[o_wo:o_wo + r * m], ws[o_bo:o_bo + r]
        else:
            w_use, b_use = f[s[O_W]:s[O_W] + r * m], f[s[O_B]:s[O_B] + r]
        if ws[L.P_HAVE_HELD] != 0.0 and (event & L.EV_USABLE) != 0:
            if spans_held:
                ws[L.P_SKIPPED] += 1.0
            elif (event & L.EV_HAVE_YDD) != 0:
                cov, lab = ws[o_cov:o_cov + m], ws[o_label:o_label + r]
                ok = 0
                if not label or label_sample(ydd, ws[oha:oha + dm].reshape((d, m)),
                                             ws[ohb:ohb + d], u_held, ws[o_scale:o_scale + m],
                                             p, cov, lab, ws[o_in:o_in + r]):
                    if not innov or innovation_test(cov, lab, w_use.reshape((r, m)), b_use, p,
                                                    ws[o_in:o_in + r], ws[o_is:o_is + r]):
                        ok = window_step(cov, lab, f, s, m, r) if window else 1
                    else:
                        ok = 2
                if ok == 1:
                    ws[L.P_LEARNED] += 1.0
                    if trust:
                        trust_fit(f, s, p, ws[o_v:o_v + m * m], ws[o_l:o_l + m],
                                  ws[o_ce:o_ce + m * m], ws[o_g:o_g + m * m],
                                  ws[o_z:o_z + m * r], ws[o_di:o_di + m],
                                  ws[o_wo:o_wo + r * m], ws[o_bo:o_bo + r], m, r)
                elif ok == 2:
                    ws[L.P_GATED] += 1.0
                    ws[L.P_GATED_NOW] = 1.0
        if correct:
            kind = ws[L.P_CHECK]
            if not check:
                ws[L.P_CHECK] = 0.0
            correct_model(a_bar, b_bar, w_use.reshape((r, m)), b_use, ws[o_scale:o_scale + m],
                          p, u_held, ws[o_a:o_a + dm].reshape((d, m)), ws[o_b:o_b + d],
                          ws[ofa:ofa + dm].reshape((d, m)), ws[ofb:ofb + d],
                          ws[o_cw:o_cw + n_cw])
            ws[L.P_CHECK] = kind
        return 0

    return numba.njit(**_OPTS)(update)


def replay_loop(kernel, m, o_u):
    @numba.njit
    def loop(ydd, ab, bb, us, codes, ws, f, s, lo, hi):
        for i in range(lo, hi):
            ws[L.P_EVENT] = codes[i]
            kernel(ydd[i], ab[i], bb[i], ws, f, s)
            for j in range(m):
                ws[o_u + j] = us[i, j]
    return loop


def parts(robot, overrides, blocks=11, first=300):
    ydd, ab, bb, us, codes = record(robot, overrides)
    st = fresh_step(robot, overrides)
    m, d, r = st._m, st._d, st._r
    o_u = L.workspace_layout(m, d, r)["u_held"]
    loops = {"library update_kernel": replay_loop(update_kernel(m, d, r), m, o_u),
             "copy, all parts": replay_loop(variant(m, d, r), m, o_u)}
    loops.update({f"copy without {p}": replay_loop(variant(m, d, r, (p,)), m, o_u)
                  for p in PARTS})
    loops["copy without all"] = replay_loop(variant(m, d, r, PARTS), m, o_u)
    n = codes.shape[0]

    def python(step, bind):
        if not bind:
            step._bind = lambda *a: None
        y, a, b = np.zeros(d), np.zeros((d, m)), np.zeros(d)

        def run(lo, hi, call=True):
            t0 = CLOCK()
            for i in range(lo, hi):
                e = int(codes[i])
                y[:] = ydd[i]
                a[:] = ab[i]
                b[:] = bb[i]
                if call:
                    step.update(y if e & L.EV_HAVE_YDD else None, a, b, bool(e & L.EV_FRESH),
                                bool(e & L.EV_USABLE))
                    step.hold(us[i])
            return CLOCK() - t0
        return run

    times = {k: [] for k in [*loops, "python bound", "python six arrays", "python copies only"]}
    for _ in range(blocks):
        for name, loop in loops.items():
            s = fresh_step(robot, overrides)
            loop(ydd, ab, bb, us, codes, s._ws, s._f, s._s, 0, first)
            t0 = CLOCK()
            loop(ydd, ab, bb, us, codes, s._ws, s._f, s._s, first, n)
            times[name].append((CLOCK() - t0) / (n - first))
        for name, bind in (("python bound", True), ("python six arrays", False)):
            run = python(fresh_step(robot, overrides), bind)
            run(0, first)
            times[name].append(run(first, n) / (n - first))
        times["python copies only"].append(python(st, True)(first, n, call=False) / (n - first))
    return {k: {"median_us": round(float(np.median(v)) * 1e6, 3),
                "min_us": round(float(np.min(v)) * 1e6, 3)} for k, v in times.items()}


def paired(robot, overrides, runs=3):
    pc = time.perf_counter
    out = []
    for _ in range(runs):
        t = {"bound cold": [], "bound warm": [], "six arrays cold": [], "six arrays warm": []}

        def hook(built, t=t):
            a = built.residual
            b = fresh_step(robot, overrides)
            b._bind = lambda *args: None
            ua, ub, count = a.update, b.update, [0]

            def update(*args):
                count[0] += 1
                if count[0] % 2:
                    t0 = pc()
                    res = ua(*args)
                    t1 = pc()
                    ub(*args)
                    t["bound cold"].append(t1 - t0)
                    t["six arrays warm"].append(pc() - t1)
                else:
                    t0 = pc()
                    ub(*args)
                    t1 = pc()
                    res = ua(*args)
                    t["six arrays cold"].append(t1 - t0)
                    t["bound warm"].append(pc() - t1)
                return res

            a.update = update
            for name in ("hold", "permute_held_input", "restart_filter", "reset"):
                fa, fb = getattr(a, name), getattr(b, name)

                def both(*args, fa=fa, fb=fb):
                    fa(*args)
                    fb(*args)
                setattr(a, name, both)

        execute(_request(robot, overrides, 4.0), on_build=hook)
        out.append({k: round(float(np.median(v[200:])) * 1e6, 3) for k, v in t.items()})
    return out


def phase(robot, overrides, runs=4):
    def unbind(built):
        built.residual._bind = lambda *args: None

    def learner(on_build=None, duration=4.0):
        summary = execute(_request(robot, {**overrides, "profile": "true"}, duration),
                          on_build=on_build).summary
        return summary["timing"]["breakdown_us"]["learner"]

    learner(duration=1.0)  # the compiled kernels loaded
    learner(unbind, 1.0)
    out = {"bound": [], "six arrays": []}
    for _ in range(runs):
        out["bound"].append(learner())
        out["six arrays"].append(learner(unbind))
    return {k: {"runs": v, "median": round(float(np.median(v)), 3)} for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=("parts", "paired", "phase"))
    ap.add_argument("robot")
    ap.add_argument("--set", dest="sets", action="append", default=[])
    args = ap.parse_args()
    overrides = parse_set_arguments(args.sets)
    result = {"parts": parts, "paired": paired, "phase": phase}[args.what](args.robot, overrides)
    print(json.dumps({"robot": args.robot, "overrides": overrides, args.what: result}))


if __name__ == "__main__":
    main()
