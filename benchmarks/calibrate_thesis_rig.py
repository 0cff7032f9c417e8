"""Calibrate the simulated thesis rig to what the thesis reports of its own rig, and only that.

Sources used (thesis sections): Ch. VI-A (the identification: K = 10, a from eq. (43), input
range 0-18 mm, theta >= 0, gamma = 10, 123 s; Fig. 27's counter-clockwise measured loop; the
weights of Table 3 / Fig. 31 and the loop they make, Fig. 30), Ch. VI-B ("the rise time is
within 1 second and the cooling time is around over 4 seconds"), Table 1 (0.012 in wire, 8 s
off time of the 70 C wire). Never Table 4, never a tracking run: this script runs only the
identification (controller kind ``identify_kp``: the reference is a temperature command of
the inner PI loop, the inverse KP model only adapts) and open-loop voltage steps.

Usage (from the repository root)::

    .venv/bin/python benchmarks/calibrate_thesis_rig.py target    # Table 3's features
    .venv/bin/python benchmarks/calibrate_thesis_rig.py grid      # the documented grid
    .venv/bin/python benchmarks/calibrate_thesis_rig.py refine    # Nelder-Mead from the best cell
    .venv/bin/python benchmarks/calibrate_thesis_rig.py check     # the frozen preset (rig.yaml)
    .venv/bin/python benchmarks/calibrate_thesis_rig.py figure    # docs/figures/thesis_rig_loops.png

``grid`` and ``refine`` append one JSON line per evaluated candidate to ``--log`` (default
``calibration.jsonl`` in the current folder) and print the best; ``--jobs`` (default 2)
parallel processes; ``--dt`` the step of the search (the grid uses 2 ms: the identified
weights agree with 1 ms to about 0.02, measured; ``refine`` and ``check`` use 1 ms, the
specs' step). Everything is seeded (the rig's noise seed 1; the Nelder-Mead start is the
grid's best cell), so a rerun prints the same figures.

The candidate rig has four free numbers: the thermocouple junction's ``coupling`` g and
``lag_s`` (smaexp.plants.sensors), the width ``span`` (deg C) of both transformation branches
around the 70 C Flexinol alloy's centres (heating 73, cooling 47 C), and the inner PI's
``kp`` (V/C; ki = kp / tau_wire, the wire's 5.5 s cooling time constant: the thesis gives no
gains, Ch. V-C). Everything else is the default simulated wire (DESIGN.md section 6). The
identification protocol, the same for every candidate (the thesis does not give its
excitation, Ch. VI-A): a temperature reference shaped like eq. (27), 4x slower as in
experiments/thesis/ident_kp.yaml, spanning the candidate's measured transformation range
(its steady reading of Mf - 3 C to Af + 2 C, the stressed thresholds), after a 20 s warm-up
ramp from ambient to the reference's offset; initial weights 0.1 (Table 3's column 10, whose
operators never switch on below 18 mm, still holds them).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "experiments" / "thesis-rig"
sys.path.insert(0, str(ROOT))

from smaexp.build import build  # noqa: E402
from smaexp.models.kp import KPModel  # noqa: E402
from smaexp.plants.sensors import SensorParams  # noqa: E402
from smaexp.plants.sma import SimulatedWire  # noqa: E402
from smaexp.spec import loads_spec  # noqa: E402

# -- the thesis's numbers ------------------------------------------------------------------

from smaexp.analysis.table3 import K, RANGE_MM, TABLE3, loop_of, weight_features  # noqa: E402,F401

GAMMA, DURATION_S = 10.0, 123.0    # Ch. VI-A (c), (d); K = 10 and 0-18 mm: analysis.table3
INIT_WEIGHT = 0.1          # Table 3, column 10
WARMUP_S = 20.0            # our choice (see the module docstring and docs/thesis-rig.md)
SLOWDOWN = 4.0             # eq. (27)'s frequencies / 4, as experiments/thesis/ident_kp.yaml
HEAT_CENTRE_C, COOL_CENTRE_C = 73.0, 47.0    # Dynalloy 70 C alloy: As/Af 68/78, Ms/Mf 52/42
SEED = 1

#: what the thesis reports, as numbers (Table 3 through KPModel; Ch. VI-B; Table 1)
#: and the scale of each cost term (the difference that costs 1)
TARGETS = {
    "theta11": (None, 3.0),     # deg C: the base temperature carried by theta_11
    "top": (None, 3.0),         # deg C: the loop's top, the sum of columns 1-9 (at 18 mm)
    "slope": (None, 0.2),       # deg C/mm: rising branch, least squares over 2-16 mm
    "width": (None, 1.5),       # deg C: falling minus rising branch, mean over 4-14 mm
    "npos": (45, 5.0),          # weights of columns 1-9 above 0.05 (Table 3: all 45)
    "cool_s": (8.0, 2.0),       # s: full stroke to 10 % at 0 V (Table 1: 8 s off time)
}
DATA_CCW_MIN = 1.0      # deg C: Fig. 27's measured loop counter-clockwise (hinge)
RISE_MAX_S = 1.0        # s: Ch. VI-B "within 1 second" (hinge)
COOL_MIN_S = 4.0        # s: Ch. VI-B "around over 4 seconds" (hinge)

#: the free numbers: name, lower, upper, grid values
PARAMS = [("coupling", 0.2, 1.0, [0.4, 0.5, 0.6, 0.7]),
          ("lag_s", 0.0, 8.0, [1.5, 3.0, 5.0]),
          ("span", 10.0, 40.0, [10.0, 17.0, 24.0]),
          ("kp", 0.05, 2.0, [0.25, 0.5, 1.0])]
NAMES = [p[0] for p in PARAMS]


# -- features ------------------------------------------------------------------------------

def data_width(d: np.ndarray, T: np.ndarray, dt: float, lo: float = 3.0, hi: float = 14.0) -> float:
    """Fig. 27's direction from the measured data: per 1 mm bin of the displacement, the mean
    temperature while the displacement falls minus while it rises (> 0: counter-clockwise, the
    falling branch above). Rates from a 0.2 s centred difference; bins with less than 0.1 s of
    samples on either branch are left out. NaN if no bin has both."""
    k = max(1, int(round(0.1 / dt)))
    rate = np.full(d.shape, np.nan)
    rate[k:-k] = (d[2 * k:] - d[:-2 * k]) / (2 * k * dt)
    need = int(round(0.1 / dt))
    diffs = []
    for a in np.arange(lo, hi, 1.0):
        m = (d >= a) & (d < a + 1.0)
        up, dn = m & (rate > 0.3), m & (rate < -0.3)
        if up.sum() >= need and dn.sum() >= need:
            diffs.append(T[dn].mean() - T[up].mean())
    return float(np.mean(diffs)) if diffs else math.nan


def step_behaviour(fragment: dict, dt: float = 1e-3) -> dict:
    """Ch. VI-B open loop: rise time 10-90 % of the stroke at full voltage from the cold wire;
    cooling time from 0 V (after 30 s held 2 C above the stressed Af) to 10 % of the stroke.
    (No controller: the thesis's step runs are Table 4's; these are the wire's own times.)"""
    kw = plant_kwargs(fragment)
    kw["thermocouple"] = {"noise": 0.0}
    kw["lvdt"] = {"noise": 0.0}
    p = SimulatedWire(**kw)
    p.reset()
    vmax = p.supply_range_v[1]
    d = np.array([p.step(vmax, dt)["displacement_true"] for _ in range(int(5.0 / dt))])
    t = dt * np.arange(1, d.size + 1)
    full = float(d.max())
    rise = float(t[np.argmax(d >= 0.9 * full)] - t[np.argmax(d >= 0.1 * full)])
    _, af, _, _ = p.hysteresis.thresholds()
    th = p.thermal_model
    v_hold = math.sqrt((af + 2.0 - p.ambient_c) * th.wire.resistance_ohm
                       * th.thermal.h_w_m2k * th.surface_m2)
    for _ in range(int(30.0 / dt)):
        d0 = p.step(v_hold, dt)["displacement_true"]
    dc = np.array([p.step(0.0, dt)["displacement_true"] for _ in range(int(30.0 / dt))])
    below = dc <= 0.1 * d0
    cool = float(dt * (np.argmax(below) + 1)) if below.any() else math.inf
    return {"rise_s": rise, "cool_s": cool, "stroke_mm": full}


# -- candidates ----------------------------------------------------------------------------

def transformation(span: float) -> dict:
    """Both branches ``span`` wide around the 70 C alloy's centres (zero-stress thresholds)."""
    h = span / 2.0
    return {"as_c": HEAT_CENTRE_C - h, "af_c": HEAT_CENTRE_C + h,
            "ms_c": COOL_CENTRE_C + h, "mf_c": COOL_CENTRE_C - h}


def fragment_of(x: dict) -> dict:
    """The plant fragment (rig.yaml's mapping) of a candidate."""
    return {"kind": "simulated_wire",
            "thermocouple": {"noise": 0.2, "quantization": 0.1, "offset": 0.0, "gain_error": 0.0,
                             "lag_s": round(float(x["lag_s"]), 4),
                             "coupling": round(float(x["coupling"]), 4)},
            "transformation": {k: round(v, 4) for k, v in transformation(float(x["span"])).items()}}


def plant_kwargs(fragment: dict) -> dict:
    return {k: v for k, v in fragment.items() if k != "kind"}


def wire_tau_s(fragment: dict) -> float:
    return SimulatedWire(**plant_kwargs(fragment)).thermal_model.time_constant_s()


def excitation(fragment: dict) -> tuple[float, float]:
    """(offset, amplitude) of the temperature reference: the rig's steady reading of the
    stressed Mf - 3 C to Af + 2 C (the rule of experiments/thesis/ident_kp.yaml, 46-86 C)."""
    p = SimulatedWire(**plant_kwargs(fragment))
    _, af, _, mf = p.hysteresis.thresholds()
    tc = SensorParams(**fragment["thermocouple"])
    lo, hi = tc.steady_state(mf - 3.0, p.ambient_c), tc.steady_state(af + 2.0, p.ambient_c)
    return round((lo + hi) / 2.0, 3), round((hi - lo) / 2.0, 3)


def pi_gains(fragment: dict, kp: float) -> dict:
    return {"kp": round(float(kp), 4), "ki": round(float(kp) / wire_tau_s(fragment), 5)}


def reference_of(fragment: dict, warmup_s: float = WARMUP_S, slowdown: float = SLOWDOWN) -> dict:
    """The identification's temperature reference: a ramp from ambient to the offset over
    ``warmup_s``, then eq. (27)'s shape with its frequencies divided by ``slowdown``."""
    off, amp = excitation(fragment)
    amb = SimulatedWire(**plant_kwargs(fragment)).ambient_c
    w1, w2 = 0.5 * math.pi / slowdown, 0.8 * math.pi / slowdown
    comps = [{"kind": "sine_product", "offset": off if warmup_s == 0 else 0.0, "amplitude": amp,
              "w1_rad_s": w1, "w2_rad_s": w2, "start": warmup_s}]
    if warmup_s > 0:
        comps.insert(0, {"kind": "ramp", "initial": amb, "final": off, "start": 0.0,
                         "end": warmup_s})
    return {"kind": "sum", "components": comps}


def ident_spec(fragment: dict, kp: float, dt: float, seed: int = SEED, **protocol) -> dict:
    """The Ch. VI-A identification spec of a candidate (as experiments/thesis-rig/ident_kp.yaml);
    ``protocol``: ``warmup_s``, ``slowdown`` of :func:`reference_of`."""
    return {"name": "ident_kp", "seed": seed, "duration": DURATION_S, "dt": dt,
            "reference": reference_of(fragment, **protocol), "plant": fragment,
            "controller": {"kind": "identify_kp", "model_file": "models/init_kp_0p1.json",
                           "gamma": GAMMA, "bounds": "nonnegative",
                           "temp_pid": pi_gains(fragment, kp)}}


def run_spec(spec: dict) -> dict:
    """Build a spec (as ``smaexp run`` does, relative to experiments/thesis-rig/) and run it
    without recording: measured displacement and temperature, final weights, a-priori errors."""
    loaded = loads_spec(yaml.safe_dump(spec, sort_keys=False), filename="<calibration>",
                        path=RIG / "calibration.yaml")
    b = build(loaded)
    dt = loaded.spec.dt
    n = len(b.reference_values)
    ref = b.reference_values.tolist()
    plant, ctrl = b.plant, b.controller
    meas = plant.reset(seed=loaded.spec.seed)
    ctrl.reset()
    d, T, Tt = np.empty(n), np.empty(n), np.empty(n)
    step_c, step_p = ctrl.step, plant.step
    for k in range(n):
        d[k], T[k], Tt[k] = meas["displacement"], meas["temperature"], meas["temperature_true"]
        meas = step_p(step_c(k * dt, ref[k], meas, dt)["voltage"], dt)
    return {"theta": ctrl.model.theta_.copy(), "d": d, "T": T, "T_true": Tt, "dt": dt,
            "reference": np.asarray(ref), "errors": ctrl.identification_errors()}


def cost_of(feat: dict, target: dict) -> tuple[float, dict]:
    """The calibration cost: squared scaled differences to the thesis's figures plus hinges."""
    terms = {}
    for k, (t0, scale) in TARGETS.items():
        t = target[k] if t0 is None else t0
        terms[k] = ((feat[k] - t) / scale) ** 2
    dw = feat["data_width"]
    terms["data_ccw"] = 10.0 if not math.isfinite(dw) else max(0.0, DATA_CCW_MIN - dw) ** 2
    terms["rise"] = (max(0.0, feat["rise_s"] - RISE_MAX_S) / 0.2) ** 2
    terms["cool_min"] = (max(0.0, COOL_MIN_S - feat["cool_s"]) / 0.5) ** 2
    return float(sum(terms.values())), terms


def evaluate(x: dict, dt: float, seed: int = SEED, **protocol) -> dict:
    """The cost and figures of candidate ``x`` (the free numbers, NAMES)."""
    out = evaluate_fragment(fragment_of(x), x["kp"], dt, seed, **protocol)
    out["x"] = {k: float(x[k]) for k in NAMES}
    return out


def evaluate_fragment(frag: dict, kp: float, dt: float, seed: int = SEED, **protocol) -> dict:
    """The cost and figures of any plant fragment identified with inner-PI gain ``kp``."""
    out = {"fragment": frag, "dt": dt, "seed": seed, "protocol": protocol}
    t0 = time.perf_counter()
    try:
        r = run_spec(ident_spec(frag, kp, dt, seed, **protocol))
    except Exception as exc:  # a candidate that does not build or run costs inf
        out.update(cost=math.inf, error=f"{type(exc).__name__}: {exc}")
        return out
    feat = weight_features(r["theta"])
    feat["data_width"] = data_width(r["d"], r["T"], r["dt"])
    feat.update(step_behaviour(frag))
    feat["T_meas_range"] = [float(np.min(r["T"])), float(np.max(r["T"]))]
    feat["T_true_max"] = float(np.max(r["T_true"]))
    feat["d_max"] = float(np.max(r["d"]))
    e = r["errors"][-int(round(DURATION_S / 4 / dt)):]
    feat["ident_rms_last_quarter"] = float(np.sqrt(np.nanmean(e * e)))
    cost, terms = cost_of(feat, weight_features(TABLE3))
    out.update(cost=cost, terms=terms, features=feat, theta=r["theta"].round(4).tolist(),
               wall_s=round(time.perf_counter() - t0, 1))
    return out


def _eval_star(a):
    return evaluate(*a)


# -- commands ------------------------------------------------------------------------------

def fmt(rec: dict) -> str:
    if "error" in rec:
        return f"{rec.get('x', rec['fragment'])}  ERROR {rec['error']}"
    f = rec["features"]
    xs = " ".join(f"{k}={rec['x'][k]:.3f}" for k in NAMES) if "x" in rec else ""
    return (f"cost {rec['cost']:8.3f}  {xs}  | theta11 {f['theta11']:5.1f} top {f['top']:5.1f} "
            f"slope {f['slope']:4.2f} width {f['width']:5.2f} npos {f['npos']:2d} data_ccw "
            f"{f['data_width']:5.2f} rise {f['rise_s']:.2f} cool {f['cool_s']:.2f}")


def cmd_target(args) -> None:
    f = weight_features(TABLE3)
    print("Table 3 through KPModel (K = 10, 0-18 mm, a = 2 mm, eq. (43)):")
    for k, v in f.items():
        print(f"  {k:12s} {v:8.3f}")
    u, up, dn = loop_of(TABLE3)
    for d in (2, 4, 8, 12, 16):
        print(f"  at {d:2d} mm: rising {np.interp(d, u, up):6.2f}  falling {np.interp(d, u, dn):6.2f} C")


def _log(path: Path, rec: dict) -> None:
    with path.open("a") as fh:
        fh.write(json.dumps(rec) + "\n")


def cmd_grid(args) -> None:
    cells = [dict(zip(NAMES, v)) for v in itertools.product(*(p[3] for p in PARAMS))]
    print(f"grid: {len(cells)} candidates at dt = {args.dt} s, {args.jobs} processes")
    t0 = time.perf_counter()
    recs = []
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        for rec in ex.map(_eval_star, [(c, args.dt) for c in cells]):
            _log(args.log, rec)
            recs.append(rec)
            print(fmt(rec), flush=True)
    recs.sort(key=lambda r: r["cost"])
    print(f"\n({len(recs)} runs in {time.perf_counter() - t0:.0f} s) best 8:")
    for r in recs[:8]:
        print(fmt(r))


def _best_logged(path: Path) -> dict:
    recs = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    recs = [r for r in recs if math.isfinite(r.get("cost", math.inf))]
    return min(recs, key=lambda r: r["cost"])


def cmd_refine(args) -> None:
    from scipy.optimize import minimize

    start = _best_logged(args.log)["x"] if args.start is None else json.loads(args.start)
    lo = np.array([p[1] for p in PARAMS])
    hi = np.array([p[2] for p in PARAMS])
    scale = hi - lo
    z0 = (np.array([start[k] for k in NAMES]) - lo) / scale
    print(f"Nelder-Mead from {start} at dt = {args.dt} s (coordinates scaled to the bounds)")

    def f(z):
        x = dict(zip(NAMES, lo + np.clip(z, 0.0, 1.0) * scale))
        rec = evaluate(x, args.dt)
        rec["stage"] = "refine"
        _log(args.log, rec)
        print(fmt(rec), flush=True)
        return rec["cost"]

    # initial simplex: 10 % of each parameter's range
    simplex = [z0] + [z0 + 0.1 * np.eye(len(z0))[i] for i in range(len(z0))]
    res = minimize(f, z0, method="Nelder-Mead",
                   options={"initial_simplex": np.clip(simplex, 0, 1), "maxfev": args.maxfev,
                            "xatol": 0.01, "fatol": 0.05})
    best = dict(zip(NAMES, lo + np.clip(res.x, 0.0, 1.0) * scale))
    print(f"\nbest after {res.nfev} evaluations: cost {res.fun:.3f}", best)
    print("plant fragment:", json.dumps(fragment_of(best)))
    print("inner PI:", pi_gains(fragment_of(best), best["kp"]),
          "excitation (offset, amplitude):", excitation(fragment_of(best)))


def frozen() -> tuple[dict, dict]:
    """The frozen preset: experiments/thesis-rig/rig.yaml and ident_kp.yaml's inner PI."""
    frag = yaml.safe_load((RIG / "rig.yaml").read_text())
    ident = yaml.safe_load((RIG / "ident_kp.yaml").read_text())
    return frag, ident


def cmd_check(args) -> None:
    frag, _ = frozen()
    x = _frozen_x()
    assert fragment_of(x) == frag, "rig.yaml is not the fragment of its own parameters"
    target = weight_features(TABLE3)
    print("frozen rig:", x)
    for seed in args.seeds:
        rec = evaluate(x, args.dt, seed)
        print(f"seed {seed}: " + fmt(rec))
        if seed == args.seeds[0]:
            f = rec["features"]
            print("  figure        ours    Table 3")
            for k in ("theta11", "top", "slope", "width", "npos", "rise_at_16"):
                print(f"  {k:12s} {f[k]:7.2f}  {target[k]:7.2f}")
            print(f"  data_width {f['data_width']:.2f} C (Fig. 27: > 0), rise {f['rise_s']:.2f} s "
                  f"(< 1), cool {f['cool_s']:.2f} s (Table 1: 8, VI-B: > 4), measured T "
                  f"{f['T_meas_range'][0]:.1f}-{f['T_meas_range'][1]:.1f} C, true max "
                  f"{f['T_true_max']:.1f} C, identification RMS (last quarter) "
                  f"{f['ident_rms_last_quarter']:.2f} C")
            print("  cost terms:", {k: round(v, 3) for k, v in rec["terms"].items()})
            np.set_printoptions(precision=3, suppress=True, linewidth=120)
            print(np.array(rec["theta"]))


def _frozen_x() -> dict:
    frag, ident = frozen()
    tc, tr = frag["thermocouple"], frag["transformation"]
    return {"coupling": tc["coupling"], "lag_s": tc["lag_s"], "span": tr["af_c"] - tr["as_c"],
            "kp": ident["controller"]["temp_pid"]["kp"]}


def cmd_protocol(args) -> None:
    """How much the frozen rig's identified weights depend on the excitation we chose (the
    thesis does not give it): the warm-up ramp and the slow-down of eq. (27)."""
    x = _frozen_x()
    print("frozen rig:", x)
    for proto in ({}, {"warmup_s": 0.0}, {"warmup_s": 10.0}, {"warmup_s": 40.0},
                  {"slowdown": 2.0}, {"slowdown": 8.0}):
        rec = evaluate(x, args.dt, SEED, **proto)
        print(f"{json.dumps(proto) or 'as chosen':24s} " + fmt(rec))


def _repository_relative(path: Path) -> dict:
    """Rewrite a model file's provenance paths (the initial model file) relative to the
    repository root, so that no machine's folders are committed; returns the provenance."""
    doc = json.loads(path.read_text())
    prov = doc["provenance"]
    f = prov.get("initial_model_file")
    if f and Path(f).is_absolute() and Path(f).resolve().is_relative_to(ROOT):
        prov["initial_model_file"] = Path(f).resolve().relative_to(ROOT).as_posix()
        path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n")
    return prov


def hypotheses() -> dict[str, tuple[dict, float]]:
    """Other explanations of a 37-56 C measured loop, each with the same protocol (item 2 of
    docs/thesis-rig.md): (fragment, inner-PI kp)."""
    frag, _ = frozen()
    x = _frozen_x()
    tc = dict(frag["thermocouple"])
    default_tr = transformation(10.0)          # Dynalloy's 10 C wide branches
    # a different alloy read by a good junction: heating branch at the measured 37-56 C under
    # the 500 g load (+6.7 C), 19 C wide
    shift = 0.5 * 9.80665 / (math.pi * 0.3048e-3 ** 2 / 4) / 1e6 / 10.0
    heat = (37.0 - shift, 56.0 - shift)

    def alloy(gap: float) -> dict:
        return {"as_c": round(heat[0], 3), "af_c": round(heat[1], 3),
                "ms_c": round(heat[1] - gap, 3), "mf_c": round(heat[0] - gap, 3)}
    return {
        "review probe: lag 5 s, offset -30 C, 10 C wire": (
            {"kind": "simulated_wire", "thermocouple": {**tc, "coupling": 1.0, "offset": -30.0},
             "transformation": default_tr}, x["kp"]),
        "lag 5 s, coupling 0.5, 10 C wire (no broadening)": (
            {"kind": "simulated_wire", "thermocouple": tc, "transformation": default_tr}, x["kp"]),
        "coupling 0.5, no lag, calibrated wire": (
            {**frag, "thermocouple": {**tc, "lag_s": 0.0}}, x["kp"]),
        "different alloy (26 C gap), good junction, lag 5 s": (
            {"kind": "simulated_wire", "thermocouple": {**tc, "coupling": 1.0},
             "transformation": alloy(26.0)}, x["kp"]),
        "different alloy (10 C gap), good junction, lag 5 s": (
            {"kind": "simulated_wire", "thermocouple": {**tc, "coupling": 1.0},
             "transformation": alloy(10.0)}, x["kp"]),
    }


def cmd_hypotheses(args) -> None:
    for name, (frag, kp) in hypotheses().items():
        rec = evaluate_fragment(frag, kp, args.dt, SEED)
        print(f"{name}:\n  " + fmt(rec))
        if "features" in rec:
            f = rec["features"]
            print(f"  measured T {f['T_meas_range'][0]:.1f}-{f['T_meas_range'][1]:.1f} C, "
                  f"d_max {f['d_max']:.1f} mm, true max {f['T_true_max']:.1f} C", flush=True)


def cmd_models(args) -> None:
    """After the calibration is frozen: run the thesis-settings identification specs through
    the normal run path (``smaexp run``) and copy their final models into
    experiments/thesis-rig/models/ (what fixed_kp.yaml and the comparison start from)."""
    import shutil
    import tempfile

    from smaexp.run.session import execute
    from smaexp.spec import load_spec

    copies = {"ident_kp.yaml": {"inverse_kp": "inverse_kp_vi_a.json"},
              "ident_glomap.yaml": {"inverse_glomap": "inverse_glomap_v_f.json",
                                    "inverse_glomap_rate": "inverse_glomap_rate_v_f.json"}}
    with tempfile.TemporaryDirectory() as tmp:
        for spec, files in copies.items():
            out = execute(load_spec(RIG / spec), tmp)
            art = out.meta["artifacts"] or {}
            print(f"{spec}: run {out.run_id} {out.meta['status']}")
            for stem, dest in files.items():
                shutil.copyfile(out.run_dir / art[stem], RIG / "models" / dest)
                prov = _repository_relative(RIG / "models" / dest)
                print(f"  {stem} -> experiments/thesis-rig/models/{dest} (fit_rms "
                      f"{prov.get('fit_rms')})")


def cmd_figure(args) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frag, _ = frozen()
    x = _frozen_x()
    r = run_spec(ident_spec(frag, x["kp"], args.dt))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ax = axes[0]
    for theta, name, style in ((TABLE3, "Table 3 (thesis)", "k"), (r["theta"], "ours, 123 s", "C3")):
        u, up, dn = loop_of(theta)
        ax.plot(u, up, style, label=f"{name}, rising")
        ax.plot(u, dn, style, ls="--", label=f"{name}, falling")
    ax.set(xlabel="displacement (mm)", ylabel="model temperature (C)",
           title="Identified inverse KP loop, 0-18-0 mm (Fig. 30)")
    ax.legend(fontsize=8)
    ax = axes[1]
    dt = r["dt"]
    m = np.arange(r["d"].size) * dt >= WARMUP_S
    ax.plot(r["d"][m][::20], r["T"][m][::20], lw=0.5, color="C0", label="measured (this rig)")
    ax.plot(r["d"][m][::20], r["T_true"][m][::20], lw=0.5, color="C1", alpha=0.6,
            label="wire's true temperature")
    ax.set(xlabel="displacement (mm)", ylabel="temperature (C)",
           title="Identification data (Fig. 27's plane)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs" / "figures" / "thesis_rig_loops.png"
    fig.savefig(out, dpi=110)
    print("wrote", out.relative_to(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("command", choices=["target", "grid", "refine", "check", "protocol",
                                        "hypotheses", "models", "figure"])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dt", type=float, default=None)
    ap.add_argument("--log", type=Path, default=Path("calibration.jsonl"))
    ap.add_argument("--start", default=None, help="refine: start point as JSON (default: best logged)")
    ap.add_argument("--maxfev", type=int, default=40)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args(argv)
    if args.dt is None:
        args.dt = 2e-3 if args.command == "grid" else 1e-3
    {"target": cmd_target, "grid": cmd_grid, "refine": cmd_refine, "check": cmd_check,
     "protocol": cmd_protocol, "hypotheses": cmd_hypotheses, "models": cmd_models,
     "figure": cmd_figure}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
