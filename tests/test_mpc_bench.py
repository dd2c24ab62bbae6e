"""`vcl bench --mpc` measures what it says (figures are not judged here: they are the bench's)."""

from __future__ import annotations

import math

from vcl.controllers.mpc.bench import format_mpc, mpc_bench


def test_mpc_bench_times_constrained_samples_with_active_bounds():
    res = mpc_bench(replication=False, quick=True)
    assert all(math.isfinite(x) and x > 0 for x in
               (res.unconstrained_us, res.constrained_us, res.soft_outputs_us))
    assert res.active_bounds >= 1  # the constrained figure is of a QP with bounds active
    assert "one constrained sample" in format_mpc(res)
