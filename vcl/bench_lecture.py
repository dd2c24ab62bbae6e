"""``vcl bench --lecture``: one lecture followed by a class, beside other sessions (issue 10).

The instructor's session runs the DC motor under PID in Auto and broadcasts; ``followers``
clients follow it (``hello`` with the join code) and ``others`` sessions run their own labs at
real time. Over a window of wall time the benchmark reports, as medians over the clients:

- the instructor's frame rate and each follower's, in frames per second;
- each follower's delay behind the instructor: for every frame (known by its simulated time),
  the wall time the follower received it minus the time the instructor's client did; the median
  and the 95th percentile over every follower's frames (the issue's target: p95 <= 150 ms);
- the other sessions' real-time factor (simulated seconds per wall second; 1 is real time).

Every client runs in this process (asyncio), as the ladder's do, and decodes only a frame's
time; on a small machine the clients share the cores with the server, so the delays include
their own reading, and the load is reported beside the figures.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .bench import AUTO_SETUP, Server, _LightClient, _load, running_server

__all__ = ["LectureResult", "lecture_bench", "format_lecture", "TOKEN"]

#: The instructor token of the benchmark's own server.
TOKEN = "bench-instructor-token"


class _Joining(_LightClient):
    """A light client whose hello carries more (the instructor's token, a join code)."""

    def __init__(self, url: str, **hello: Any) -> None:
        super().__init__(url)
        self.hello = hello
        self.code: str | None = None

    async def open(self, setup: Any) -> None:
        from websockets.asyncio.client import connect

        self.ws = await connect(self.url, max_size=2**24, open_timeout=60)
        await self.ws.send(json.dumps({"type": "hello", "session": None, **self.hello}))
        while True:
            msg = json.loads(await self.ws.recv())
            if msg.get("type") == "welcome":
                break
            if msg.get("type") == "error":
                raise RuntimeError(f"refused: {msg.get('message')}")
        for m in setup:
            await self.ws.send(json.dumps(m))
        self._reader = asyncio.create_task(self._read())

    async def broadcast(self) -> str:
        """Start the broadcast; its join code."""
        await self.ws.send(json.dumps({"type": "broadcast", "on": True}))
        self._reader.cancel()  # read the answer here, then go on recording frames
        with contextlib.suppress(BaseException):
            await self._reader
        while True:
            raw = await self.ws.recv()
            if raw.startswith('{"type":"broadcast"'):
                msg = json.loads(raw)
                if msg.get("code"):
                    self.code = msg["code"]
                    break
        self._reader = asyncio.create_task(self._read())
        return self.code


@dataclass
class LectureResult:
    followers: int
    others: int
    window_s: float
    instructor_fps: float
    follower_fps_median: float
    follower_fps_min: float
    delay_median_ms: float
    delay_p95_ms: float
    delay_max_ms: float
    frames_matched: int
    others_rtf_median: float | None
    others_rtf_min: float | None
    server_cpu_per_s: float | None
    client_cpu_per_s: float
    load: list[float]
    errors: list[str]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def ok(self) -> bool:
        """The issue's target: every follower within 150 ms (p95), the others at real time."""
        rt = self.others_rtf_min is None or self.others_rtf_min >= 0.95
        return self.delay_p95_ms <= 150.0 and rt and self.follower_fps_min > 0


def _delays(instructor: _LightClient, follower: _LightClient, t0: float, t1: float
            ) -> np.ndarray:
    """Per frame the follower received in [t0, t1]: its wall time minus the instructor's."""
    seen = dict(zip(instructor.sim_t, instructor.wall, strict=True))
    i, j = follower._span(t0, t1)
    out = [follower.wall[k] - seen[t] for k in range(i, j)
           if (t := follower.sim_t[k]) in seen]
    return np.asarray(out)


async def _run(server: Server, followers: int, others: int, window: float, warmup: float,
               progress: Callable[[str], None]) -> LectureResult:
    teacher = _Joining(server.url, instructor=TOKEN)
    await teacher.open(AUTO_SETUP)
    code = await teacher.broadcast()
    progress(f"lecture {code}: {others} other sessions, {followers} followers joining ...")
    busy = [_LightClient(server.url) for _ in range(others)]
    class_ = [_Joining(server.url, follow=code) for _ in range(followers)]
    for group, setup in ((busy, AUTO_SETUP), (class_, ())):
        for k in range(0, len(group), 25):  # in batches: a connect storm is not the point
            await asyncio.gather(*(c.open(setup) for c in group[k : k + 25]))
    await asyncio.sleep(warmup)
    progress(f"measuring for {window:g} s ...")
    cpu0, own0 = server.cpu(), time.process_time()
    t0 = time.perf_counter()
    await asyncio.sleep(window)
    t1 = time.perf_counter()
    cpu1, own1 = server.cpu(), time.process_time()
    load = _load()
    delays = [d for f in class_ for d in _delays(teacher, f, t0, t1)]
    fps = [len(f.gaps(t0, t1)) / (t1 - t0) for f in class_] or [0.0]
    rtf = [c.rate(t0, t1) for c in busy]
    errors = [e for c in (teacher, *busy, *class_) for e in c.errors][:10]
    for c in (teacher, *busy, *class_):
        await c.close()
    d = np.asarray(delays) * 1e3 if delays else np.asarray([np.nan])
    return LectureResult(
        followers=followers, others=others, window_s=t1 - t0,
        instructor_fps=len(teacher.gaps(t0, t1)) / (t1 - t0),
        follower_fps_median=float(np.median(fps)), follower_fps_min=float(np.min(fps)),
        delay_median_ms=float(np.median(d)), delay_p95_ms=float(np.percentile(d, 95)),
        delay_max_ms=float(np.max(d)), frames_matched=len(delays),
        others_rtf_median=float(np.median(rtf)) if rtf else None,
        others_rtf_min=float(np.min(rtf)) if rtf else None,
        server_cpu_per_s=None if cpu0 is None or cpu1 is None else (cpu1 - cpu0) / (t1 - t0),
        client_cpu_per_s=(own1 - own0) / (t1 - t0), load=load, errors=errors)


def lecture_bench(followers: int = 300, others: int = 50, window: float = 10.0,
                  warmup: float = 3.0, progress: Callable[[str], None] = lambda s: None
                  ) -> LectureResult:
    """Start a server, run the lecture with its class and the other sessions, measure."""
    with running_server({"VCL_INSTRUCTOR_TOKEN": TOKEN, "VCL_MAX_SESSIONS": "100000"}) as srv:
        return asyncio.run(_run(srv, followers, others, window, warmup, progress))


def format_lecture(r: LectureResult) -> str:
    rtf = ("no other sessions" if r.others_rtf_median is None else
           f"real-time factor median {r.others_rtf_median:.3f}, lowest {r.others_rtf_min:.3f}")
    cpu = "" if r.server_cpu_per_s is None else f"; server CPU {r.server_cpu_per_s:.2f} s/s"
    return "\n".join([
        f"lecture: {r.followers} followers of one broadcast, {r.others} other sessions, "
        f"{r.window_s:.1f} s measured (load {', '.join(f'{x:.1f}' for x in r.load)}; "
        f"{os.cpu_count()} cores{cpu}; these clients {r.client_cpu_per_s:.2f} CPU s/s)",
        f"  instructor: {r.instructor_fps:.1f} frames/s",
        f"  followers:  {r.follower_fps_median:.1f} frames/s median (lowest "
        f"{r.follower_fps_min:.1f})",
        f"  delay behind the instructor: median {r.delay_median_ms:.1f} ms, p95 "
        f"{r.delay_p95_ms:.1f} ms, max {r.delay_max_ms:.1f} ms over {r.frames_matched} frames "
        f"(target p95 <= 150 ms: {'met' if r.delay_p95_ms <= 150 else 'NOT met'})",
        f"  other sessions: {rtf}",
        *(f"  error: {e}" for e in r.errors),
    ])


if __name__ == "__main__":
    import sys

    res = lecture_bench(progress=lambda s: print(s, file=sys.stderr, flush=True))
    print(format_lecture(res))
