"""`vcl bench --lecture` (issue 10) at a small scale: the real server, an instructor's broadcast
followed by real websocket clients beside other sessions. What is checked is what the figures
rest on (every frame of the instructor reaches every follower, the same frame matched by its
time), never a speed: speeds are the benchmark's to measure."""

from __future__ import annotations

from vcl.bench_lecture import format_lecture, lecture_bench


def test_every_follower_gets_every_frame_of_the_instructor():
    r = lecture_bench(followers=4, others=2, window=3.0, warmup=1.0)
    assert not r.errors
    assert r.instructor_fps > 0 and r.follower_fps_min > 0
    # The followers get the instructor's frames, one for one (a frame is encoded once and
    # sent to all): as many per second, each found among the instructor's by its time.
    assert abs(r.follower_fps_median - r.instructor_fps) <= 1.0 / r.window_s
    assert r.frames_matched >= 4 * (r.instructor_fps * r.window_s - 2)
    assert r.delay_max_ms < 10_000 and r.others_rtf_median is not None
    text = format_lecture(r)
    assert "4 followers of one broadcast, 2 other sessions" in text
    assert "target p95 <= 150 ms" in text
