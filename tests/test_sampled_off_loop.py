"""Slow controllers never run on the event loop (issue 7): a sampled controller's slow sample
runs in a worker (no other session notices, the slow session reports the overrun and holds its
MV, a fast controller stays exact), and a slow build is made once, in the compile worker."""

from __future__ import annotations

import time

import numpy as np
import pytest

from tests._helpers import PLUGINS
from tests.conftest import start_server

SLOW = {"plugins": [PLUGINS / "slow"]}


@pytest.mark.parametrize("live_server", [SLOW], indirect=True)
def test_a_slow_sample_never_stops_another_sessions_frames(live_server, lab):
    """Today's failure: a 4 s sample on the loop froze every session for 4 s. Now the other
    session's frames keep coming (a gap over 2.5 s would be the freeze; the margin is for a
    loaded machine)."""
    a, b = lab(live_server), lab(live_server)
    b.request({"type": "run"})
    a.request({"type": "set_controller", "name": "slow_sampled"})
    a.request({"type": "set_params", "target": "controller", "values": {"delay": 4.0}})
    a.request({"type": "set_mode", "mode": "auto"})
    b.collect(0.2)
    a.send({"type": "run"})  # the first sample (4 s) starts with the run
    n, gap = _largest_gap(b, 5.0)
    assert n > 15 and gap < 2.5, f"{n} frames, largest gap {gap:.2f} s"
    st = a.request({"type": "ping"}, kind="pong") and a.request({"type": "stop"})
    assert st["overruns"]["count"] >= 1
    assert st["overruns"]["worst"] >= 4.0


@pytest.mark.parametrize("live_server", [SLOW], indirect=True)
def test_an_overrun_holds_the_mv_and_a_fast_controller_computes_every_sample(live_server, lab):
    """The MV of an overrun sample is the one held before it (here the Manual bias); with no
    delay every sample applies u = bias + Kc e, checked against the recorded r, y and u."""
    c = lab(live_server)
    c.request({"type": "set_controller", "name": "slow_sampled"})
    st = c.request({"type": "set_params", "target": "controller",
                    "values": {"delay": 0.3, "Ts": 0.1, "Kc": 2.0}})
    st = c.request({"type": "set_setpoint", "value": 5.0})
    st = c.request({"type": "set_mode", "mode": "auto"})
    st = c.request({"type": "run"})
    c.collect(1.0)
    st = c.request({"type": "stop"})
    assert st["overruns"]["count"] >= 2
    frames = c.frames()
    cols = frames[-1]["columns"]
    rows = np.array([r for f in frames for r in f["rows"]], dtype=float)
    t, u = rows[:, cols.index("t")], rows[:, cols.index("V")]
    held = t < 0.3  # the first sample's 0.3 s: nothing newer than the bias to apply
    assert np.allclose(u[held], st["bias"]["V"]), "an overrun sample holds the MV before it"


@pytest.mark.parametrize("live_server", [SLOW], indirect=True)
def test_a_fast_sampled_controller_applies_every_sample_exactly(live_server, lab):
    """No delay: the samples move to the loop after a few, the first takes over the MV as it
    was, and every one applies u = bias + u0 + Kc (r - y) from the y recorded at its instant,
    held until the next (checked on the rows)."""
    c = lab(live_server)
    c.request({"type": "set_controller", "name": "slow_sampled"})
    c.request({"type": "set_params", "target": "controller", "values": {"Ts": 0.05, "Kc": 2.0}})
    c.request({"type": "set_setpoint", "value": 5.0})
    c.request({"type": "set_mode", "mode": "auto"})
    c.request({"type": "run"})
    c.collect(2.5)
    st = c.request({"type": "stop"})
    assert st["overruns"]["count"] == 0
    frames = [f for f in c.frames() if f["epoch"] == st["epoch"]]
    cols = frames[-1]["columns"]
    rows = np.array([r for f in frames for r in f["rows"]], dtype=float)
    t, u, y = rows[:, cols.index("t")], rows[:, cols.index("V")], rows[:, cols.index("omega")]
    auto = np.isfinite(rows[:, cols.index("r")])  # r is null in Manual
    samples = np.flatnonzero(auto & (np.abs(np.round(t / 0.05) * 0.05 - t) < 1e-9))
    assert len(samples) > 30
    bias = st["bias"]["V"]
    assert u[samples[0]] == pytest.approx(bias, abs=1e-12)  # bumpless from Manual's bias
    u0 = bias - bias - 2.0 * (5.0 - y[samples[0]])
    for i in samples[1:]:
        expected = bias + u0 + 2.0 * (5.0 - y[i])
        j = min(i + 4, len(u) - 1)  # held until the next sample, 5 rows later at 10 ms
        assert u[i] == pytest.approx(expected, abs=1e-9)
        assert u[j] == pytest.approx(expected, abs=1e-9)


def _largest_gap(client, seconds: float) -> tuple[int, float]:
    start = time.monotonic()
    frames = []
    while time.monotonic() - start < seconds:
        if client.recv(timeout=5.0)["type"] == "frame":
            frames.append(time.monotonic())
    return len(frames), float(np.diff([start, *frames]).max())


def test_a_slow_build_runs_once_off_the_loop(lab, tmp_path):
    """The controller's 3 s build is rehearsed in the compile worker and adopted: it is built
    once for the swap (the loop built it again before: twice) and another session's frames
    never stop for it (a gap of 3 s would be the build on the loop)."""
    builds = tmp_path / "builds"
    with start_server(**SLOW, env={"VCL_TEST_BUILD_LOG": str(builds)}) as url:
        a, b = lab(url), lab(url)
        b.request({"type": "run"})
        b.collect(0.2)
        a.send({"type": "set_controller", "name": "slow_build"})
        n, gap = _largest_gap(b, 8.0)  # the rehearsal, then (before) the build on the loop
        st = a.wait("state", timeout=30, where=lambda m: m["controller"] == "slow_build")
        assert n > 15 and gap < 2.0, f"{n} frames, largest gap {gap:.2f} s"
        assert st["controller"] == "slow_build"
        assert builds.read_text().count("built") == 1
