"""``lar-sim validate [--quick]``: the thesis reproductions, thesis vs ours, with pass bands.

Each row is a figure of the thesis, ours from a fresh run, and the band ours must fall in; the
command exits 1 if any row falls outside. ``--quick`` runs a short subset (the test suite does).

- Table 3.3 statics: Fitzsimmons converges, CP resultant <= epsilon_f = 1.5 N (Eq. 3.13).
- Fig. 3.10: open loop from the Fitzsimmons statics drifts up to 1.5 mm in the focal plane and
  3 mm out of it; ours within a factor 2 of that (the drift comes from the mass lumping gap).
- Beyond the thesis: from the refined statics, <= 0.1 mm.
- Section 4.2.9 (triple tether, zenith 60, azimuth 0, U_g 10 m/s, wind angle 180, turbulence,
  k_d 4 s, k_p 1, k_i 1/s): max CP error 0.28 m in the focal plane and 0.23 m out of it; our
  median over seeds within a factor 2; the uncontrolled error larger than the controlled.
- Nahon (1999): the system is a low-pass filter on gusts: payload response per unit gust at
  0.3-1 Hz below a tenth of that at 0.005-0.02 Hz.
- Nahon, Gilardi & Lambert (JGCD 2002): 50 kW per winch, reported beside our peak (no band).
"""

from __future__ import annotations

import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import scenario as scenario_mod
from . import statics
from .model import build
from .run import Progress
from .simulation import Simulation


@dataclass
class Row:
    name: str
    thesis: str
    ours: float | str
    band: tuple[float, float] | None
    unit: str = ""

    @property
    def ok(self) -> bool:
        if self.band is None:
            return True
        return isinstance(self.ours, float) and self.band[0] <= self.ours <= self.band[1]


def open_loop_drift(model, eq, duration):
    """Max CP error (in the focal plane, out of it) [m] of an open-loop run from ``eq``."""
    sim = Simulation(model, eq)
    e = []
    for _ in range(int(round(duration / sim.period))):
        sim.advance()
        e.append(sim.measure().cp_error)
    e = np.array(e)
    return float(np.max(np.hypot(e[:, 0], e[:, 1]))), float(np.max(np.abs(e[:, 2])))


def turbulent_case(zenith=60.0, gains=(4.0, 1.0, 1.0)):
    return scenario_mod.load("triple_sphere").with_overrides(**{
        "wind.turbulence.enabled": True, "pointing.zenith_deg": zenith,
        "controller.kd": gains[0], "controller.kp": gains[1], "controller.ki": gains[2]})


def _one(args):
    zenith, gains, seed, control, duration = args
    from .run import simulate as sim_run
    from .report import summarize_run, load_run
    import os
    import tempfile

    scn = turbulent_case(zenith, gains)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "run.mcap")
        res = sim_run(scn, duration, control=control, out=path, seed=seed, progress=False)
        s = summarize_run(load_run(path))
    res.update({k: v for k, v in s.items() if k.startswith(("max_error", "response_per", "winch_power"))})
    return res


def validate(quick: bool = False, seeds: int = 10, duration: float = 300.0, workers: int = 2,
             progress: bool = True) -> list[Row]:
    rows: list[Row] = []
    base = scenario_mod.load("triple_sphere")
    model = build(base)
    cases = [(0.0, 0.0), (60.0, 0.0), (60.0, 60.0)]
    fz = {}
    for za, az in cases:
        eq = statics.fitzsimmons(model, statics.desired_cp(500.0, za, az))
        fz[(za, az)] = eq
        rows.append(Row(f"Table 3.3 statics {za:g}/{az:g}: CP resultant", "<= 1.5 N",
                        eq.residual_force, (0.0, 1.5), "N"))
    drift_t = 20.0 if quick else 60.0
    drift_cases = [(60.0, 0.0)] if quick else cases
    worst_in = worst_out = 0.0
    for za, az in drift_cases:
        i, o = open_loop_drift(model, fz[(za, az)], drift_t)
        worst_in, worst_out = max(worst_in, i), max(worst_out, o)
        r_in, r_out = open_loop_drift(model, statics.refine(model, fz[(za, az)]), drift_t)
        rows.append(Row(f"from refined statics {za:g}/{az:g}, {drift_t:g} s: max CP error",
                        "(beyond the thesis)", 1e3 * max(r_in, r_out), (0.0, 0.1), "mm"))
    rows.append(Row(f"Fig. 3.10 open loop from Fitzsimmons, in plane ({drift_t:g} s)", "1.5 mm",
                    1e3 * worst_in, (0.0, 3.0), "mm"))
    rows.append(Row(f"Fig. 3.10 open loop from Fitzsimmons, out of plane ({drift_t:g} s)", "3 mm",
                    1e3 * worst_out, (0.0, 6.0), "mm"))

    n = 1 if quick else seeds
    dur = 60.0 if quick else duration
    jobs = [(60.0, (4.0, 1.0, 1.0), s, c, dur) for s in range(1, n + 1) for c in (True, False)]
    bar = Progress(len(jobs), "validate (turbulent runs)", enabled=progress, delay=0.0)
    results = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for k, r in enumerate(ex.map(_one, jobs)):
            results.append(r)
            bar.update(k + 1, f"{time.perf_counter() - t0:6.0f} s")
    bar.close()
    ctrl = [r for r in results if r["control"]]
    unc = [r for r in results if not r["control"]]
    key_in = "max_error_in_focal_plane_after_ramp" if not quick else "max_error_in_focal_plane"
    key_out = "max_error_out_of_focal_plane_after_ramp" if not quick else "max_error_out_of_focal_plane"
    med = lambda rs, k: float(np.nanmedian([r[k] for r in rs]))  # noqa: E731
    if not quick:
        rows.append(Row(f"Sec. 4.2.9 controlled 60/0, in plane (median of {n} seeds, after the gain ramp)",
                        "0.28 m", med(ctrl, key_in), (0.14, 0.56), "m"))
        rows.append(Row(f"Sec. 4.2.9 controlled 60/0, out of plane (median of {n} seeds)", "0.23 m",
                        med(ctrl, key_out), (0.115, 0.46), "m"))
        rows.append(Row("controlled / uncontrolled max error (in plane + out), median", "< 1",
                        (med(ctrl, key_in) + med(ctrl, key_out)) / (med(unc, key_in) + med(unc, key_out)),
                        (0.0, 1.0)))
    lo = med(unc, "response_per_gust_low")
    hi = med(unc, "response_per_gust_high")
    rows.append(Row("Nahon (1999) low-pass: response per gust, 0.3-1 Hz / 0.005-0.02 Hz", "<< 1",
                    hi / lo if lo > 0 else math.nan, (0.0, 0.1)))
    rows.append(Row("peak winch power, controlled (Nahon et al. 2002: 50 kW)", "50 kW",
                    max(r.get("winch_power_max", 0.0) for r in ctrl) / 1e3, None, "kW"))
    return rows


def print_table(rows: list[Row]) -> str:
    out = [f"{'reproduction':<78} {'thesis':>10} {'ours':>10}  band         ok"]
    for r in rows:
        ours = f"{r.ours:.4g}" if isinstance(r.ours, float) else str(r.ours)
        band = "-" if r.band is None else f"[{r.band[0]:g}, {r.band[1]:g}]"
        out.append(f"{r.name:<78} {r.thesis:>10} {ours:>10} {r.unit:<3} {band:<12} {'yes' if r.ok else 'NO'}")
    return "\n".join(out)


def main_validate(quick: bool, seeds: int, duration: float) -> int:
    rows = validate(quick=quick, seeds=seeds, duration=duration)
    print(print_table(rows))
    bad = [r for r in rows if not r.ok]
    if bad:
        print(f"{len(bad)} reproduction(s) outside their band", file=sys.stderr)
        return 1
    return 0
