"""``vcl bench --mpc``: what one MPC sample and the Table 4-1 replication cost.

The issue's targets (CSTR, Np = 12, Nc = 3): one unconstrained sample <= 20 us, one constrained
sample <= 100 us including the estimator, the 48 x 2 x 2 replication under 2 minutes on two
cores. A sample is `MPC.step` as the engine calls it (the signals built once, outside the
timing), on the nonlinear reactor linearised at its steady state, row 2 (method I with the
standard estimator). Each figure is the median over repeated batches, in wall-clock time and
in the process's CPU time (which a loaded machine's preemptions do not inflate); the load
average is reported beside them, since other work on the machine slows every one of them.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

__all__ = ["MPCBench", "mpc_bench", "format_mpc"]

#: Bounds of the constrained samples: hard on both MVs and the outlet flow's rate, and (for
#: the last figure) a soft upper bound on the concentration.
BOXED = {"umin_Tc": 290.0, "umax_Tc": 301.0, "umin_F": 0.05, "umax_F": 0.15, "dumax_F": 0.002}
SOFT = {**BOXED, "ymax_c": 0.9}


@dataclass(frozen=True)
class MPCBench:
    unconstrained_us: float
    constrained_us: float
    soft_outputs_us: float
    active_bounds: int  # bounds active in the constrained sample timed
    replication_s: float | None
    workers: int
    load: tuple[float, float, float]
    solver: str = "daqp"
    #: the same three samples in CPU time of the process
    cpu_us: tuple[float, float, float] = (math.nan, math.nan, math.nan)

    def as_dict(self) -> dict:
        return asdict(self)


def _sample_us(params: dict[str, float], batches: int,
               per: int, move: float = 0.05) -> tuple[float, float, int]:
    import numpy as np

    from vcl.engine import Simulation
    from vcl.registry import default_registry
    from vcl.signals import Signal

    reg = default_registry()
    cls = reg.controller("mpc")
    sim = Simulation(reg.plant("cstr")(), cls({"row": 2, "Np": 12, "Nc": 3}))
    sim.set_controller_params(params)
    sim.advance(100)
    y = sim.controller_signals().y
    # A set point away from the state, so that the bounds are active while it is timed.
    sim.set_signal("setpoint:c", Signal("constant", offset=float(y[0]) - move))
    sim.set_signal("setpoint:h", Signal("constant", offset=float(y[1]) + move))
    sim.set_mode("auto")
    sim.advance(2500)
    ctrl = sim.controller
    sig = sim.sample_signals()
    ctrl.step(sig)
    # The sample's own note lists its active bounds ("t = ...: Tc at its lower bound at move
    # 1; ..."); the standing note on the Analysis tab's unconstrained law is not one of them.
    active = sum(len(n.split(";")) for n in ctrl.notes() if n.startswith("t = "))
    m = ctrl._m.copy()
    times, cpu = [], []
    for _ in range(batches):
        t, c = time.perf_counter(), time.process_time()
        for _ in range(per):
            ctrl._m = m  # the same sample each time (its memory restored)
            ctrl.step(sig)
        times.append((time.perf_counter() - t) / per * 1e6)
        cpu.append((time.process_time() - c) / per * 1e6)
    assert np.all(np.isfinite(ctrl._m))
    return statistics.median(times), statistics.median(cpu), active


def mpc_bench(replication: bool = True, workers: int | None = None, quick: bool = False,
              progress: Callable[[str], None] = lambda s: None) -> MPCBench:
    batches, per = (5, 200) if quick else (15, 1000)
    progress("mpc: unconstrained sample ...")
    # The reactor's own actuator range bounds every sample (its coolant is liquid water): a
    # move of 0.05 asks for coolant below 273.15 K, so the unconstrained sample is timed on a
    # move of 0.01, inside the range (no QP is then solved).
    free, free_cpu, free_active = _sample_us({}, batches, per, move=0.01)
    assert free_active == 0, "the unconstrained sample hit a bound"
    progress("mpc: constrained sample ...")
    boxed, boxed_cpu, active = _sample_us(BOXED, batches, per)
    progress("mpc: constrained sample with soft output bounds ...")
    soft, soft_cpu, _ = _sample_us(SOFT, batches, per)
    rep = None
    workers = workers or os.cpu_count() or 1
    if replication:
        from .replicate import run_all

        progress(f"mpc: the 48 x 2 x 2 replication on {workers} processes ...")
        t = time.perf_counter()
        run_all(workers=workers, progress=False)
        rep = time.perf_counter() - t
    return MPCBench(free, boxed, soft, active, rep, workers, os.getloadavg(),
                    cpu_us=(free_cpu, boxed_cpu, soft_cpu))


def format_mpc(res: MPCBench) -> str:
    fc, bc, sc = res.cpu_us
    lines = [
        "MPC on the CSTR (Np = 12, Nc = 3, row 2: method I with the standard estimator)",
        "                                   wall      CPU",
        f"  one unconstrained sample       {res.unconstrained_us:8.1f} {fc:8.1f} us   "
        "(target <= 20 us)",
        f"  one constrained sample (daqp)  {res.constrained_us:8.1f} {bc:8.1f} us   "
        f"(target <= 100 us; {res.active_bounds} bounds active)",
        f"  ... with soft output bounds    {res.soft_outputs_us:8.1f} {sc:8.1f} us",
    ]
    if res.replication_s is not None:
        lines.append(f"  Table 4-1 replication (192)    {res.replication_s:8.1f} s    "
                     f"(target < 120 s; {res.workers} processes)")
    lines.append("  load average during the run    " + ", ".join(f"{x:.2f}" for x in res.load))
    return "\n".join(lines)
