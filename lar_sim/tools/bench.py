"""``lar-sim bench``: real-time factor of the open-loop dynamics, beside MoorDyn on the same lines.

MoorDyn (PyPI ``moordyn``, C++) is given the same three 10-segment tethers and the 2-segment
leash as lumped-mass lines between fixed winch points, a free payload point and a free
aerostat point, in a "fluid" of air density, with its RK4 and a 0.5 ms step. Its internal
damping BA is per unit strain rate, so BA = C_v x segment length reproduces Eq. 4.3. The whole
system is shifted 1500 m down so that MoorDyn counts every node as immersed (it applies
buoyancy and drag only below its free surface). Timings are taken one after the other in the
same process; they are ratios, not absolute speeds (the machine is shared).
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from lar_sim import scenario as scenario_mod
from lar_sim import statics
from lar_sim.physics.model import build
from lar_sim.simulation.stepping import Simulation

_SHIFT = 1500.0


def _moordyn_input(model, eq) -> str:
    scn = model.scenario
    t = scn.tether
    g = model.gravity
    rho = float(model.air(600.0))
    P = model.extended(eq.positions)
    ba = t.damping_coefficient * float(np.mean(eq.l0[model.tether_segments]))
    lines = [
        "--------------------- MoorDyn Input File -------------------------------------",
        "lar_sim bench: triple tether + leash in air",
        "----------------------- LINE TYPES ------------------------------------------",
        "TypeName  Diam  Mass/m  EA  BA/-zeta  EI  Cd  Ca  CdAx  CaAx",
        "(name)  (m)  (kg/m)  (N)  (N-s/-)  (N-m^2)  (-)  (-)  (-)  (-)",
        f"cable  {t.diameter}  {t.linear_density}  {t.axial_stiffness}  {ba}  0  "
        f"{t.normal_drag_coefficient}  {t.added_mass_coefficient}  0  0",
        "---------------------- POINTS --------------------------------",
        "ID  Attachment  X  Y  Z  Mass  Volume  CdA  CA",
        "(#)  (-)  (m)  (m)  (m)  (kg)  (m^3)  (m^2)  (-)",
    ]
    for i, w in enumerate(model.winches):
        lines.append(f"{i + 1}  Fixed  {w[0]}  {w[1]}  {w[2] - _SHIFT}  0  0  0  0")
    p, a = P[model.payload], P[model.aerostat]
    n = model.n_tethers
    vol = scn.aerostat.buoyancy / (rho * g)
    lines.append(f"{n + 1}  Free  {p[0]}  {p[1]}  {p[2] - _SHIFT}  {scn.payload.mass}  0  "
                 f"{float(model.body_drag_area[0])}  0")
    lines.append(f"{n + 2}  Free  {a[0]}  {a[1]}  {a[2] - _SHIFT}  {scn.aerostat.mass}  {vol}  "
                 f"{float(model.body_drag_area[1])}  {scn.aerostat.added_mass_coefficient}")
    lines += ["---------------------- LINES --------------------------------------",
              "ID  LineType  AttachA  AttachB  UnstrLen  NumSegs  Outputs",
              "(#)  (name)  (#)  (#)  (m)  (-)  (-)"]
    L = model.tether_lengths(eq.l0)
    for i in range(n):
        lines.append(f"{i + 1}  cable  {i + 1}  {n + 1}  {L[i]}  {model.n_tether_segments}  -")
    lines.append(f"{n + 1}  cable  {n + 1}  {n + 2}  {scn.leash.length}  {model.n_leash_segments}  -")
    lines += ["---------------------- OPTIONS -----------------------------------------",
              "0.0005  dtM", f"{g}  g", f"{rho}  WtrDnsty", f"{_SHIFT + 100.0}  WtrDpth",
              "RK4  tScheme", "0  TmaxIC",
              "----------------------- OUTPUTS -----------------------------------------",
              "END", "------------------------- need this line --------------------------------------"]
    return "\n".join(lines) + "\n"


def _bench_moordyn(model, eq, duration: float) -> dict:
    try:
        import moordyn
    except ImportError:
        return {"available": False, "reason": "moordyn not installed (pip install moordyn)"}
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "lar.txt")
        with open(path, "w") as f:
            f.write(_moordyn_input(model, eq))
        cwd = os.getcwd()
        os.chdir(d)  # MoorDyn writes its log next to the input
        saved = os.dup(1)  # MoorDyn's C++ core prints every step to stdout: silence it
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        try:
            system = moordyn.Create(path)
            moordyn.Init(system, [], [])
            dt = 0.01
            t0 = time.perf_counter()
            t = 0.0
            for _ in range(int(round(duration / dt))):
                moordyn.Step(system, [], [], t, dt)
                t += dt
            wall = time.perf_counter() - t0
            moordyn.Close(system)
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(devnull)
            os.chdir(cwd)
    return {"available": True, "real_time_factor": duration / wall, "time_step": 0.0005}


def bench(scenario_name: str = "triple_sphere", duration: float = 20.0, moordyn: bool = True) -> dict:
    scn = scenario_mod.load(scenario_name)
    model = build(scn)
    eq = statics.equilibrium(model)
    sim = Simulation(model, eq)
    n = int(round(duration / sim.period))
    t0 = time.perf_counter()
    for _ in range(n):
        sim.advance()
    wall = time.perf_counter() - t0
    ours = {"real_time_factor": duration / wall, "time_step": sim.dt,
            "rhs_evaluations_per_second": sim.rhs_evaluations / wall,
            "microseconds_per_rhs": 1e6 * wall / sim.rhs_evaluations}
    md = _bench_moordyn(model, eq, duration) if moordyn else {"available": False, "reason": "skipped"}
    text = [f"open-loop dynamics of {scn.name}, {duration:g} s simulated, no turbulence",
            f"  lar_sim  (numpy, RK4, step {1e3 * sim.dt:.3f} ms): real-time factor "
            f"{ours['real_time_factor']:.2f}  ({ours['microseconds_per_rhs']:.1f} us per right-hand side)"]
    if md["available"]:
        text.append(f"  MoorDyn  (C++, RK4, step 0.500 ms):  real-time factor {md['real_time_factor']:.2f}")
        text.append(f"  ratio lar_sim / MoorDyn: {ours['real_time_factor'] / md['real_time_factor']:.3f}")
    else:
        text.append(f"  MoorDyn: {md['reason']}")
    return {"lar_sim": ours, "moordyn": md, "duration": duration, "text": "\n".join(text)}
