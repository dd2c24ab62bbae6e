"""Server settings: one pydantic-settings class, read once (environment variables ``VCL_*``).

``vcl serve`` builds a `Settings` from its command-line options; everything else (tests, the
benchmark) passes one to `vcl.web.create_app`. Locks are the instructor's switches of seed 2.4
(last paragraph): parts of the lab the students cannot change yet (docs/protocol.md, "Locks").
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "Locks", "get_settings"]


class Locks(BaseModel):
    """What the instructor has fixed; ``None``/``False`` leaves it free.

    Attributes
    ----------
    mode
        The only mode allowed (``"manual"``: the controller is locked in Manual).
    controller, plant
        The only controller / plant allowed.
    plant_params, controller_params
        True: those parameters cannot be changed.
    pairing
        True: the PV pairing cannot be changed.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    mode: Literal["manual", "auto"] | None = None
    controller: str | None = None
    plant: str | None = None
    plant_params: bool = False
    controller_params: bool = False
    pairing: bool = False

    def active(self) -> dict[str, object]:
        """Only the locks that are set (what the page disables)."""
        return {k: v for k, v in self.model_dump().items() if v not in (None, False)}


class Settings(BaseSettings):
    """Everything one server process needs to know.

    Attributes
    ----------
    host, port
        Address uvicorn listens on.
    plugins
        Extra module folders (``vcl serve --plugins DIR``).
    grace_period
        Seconds a disconnected session is kept so that a reload resumes it.
    max_message_bytes
        Inbound websocket messages longer than this are refused.
    rate, burst
        Token bucket per connection: messages per second, and the burst allowed.
    send_queue_bytes
        Outbound bytes one connection may have queued. Past it, frames are dropped (the history
        keeps every sample) and the connection's requests are not read until the client has
        taken what is queued; other messages are never dropped.
    tick_budget
        Wall-clock seconds of simulation one session may use per tick at "as fast as
        possible"; bounds the CPU one user takes from the others.
    fast_share
        The share of each 50 ms tick that all the "as fast as possible" sessions of a process
        may use together (they split it evenly), so that however many run at top speed, the
        real-time sessions keep the rest.
    step_budget
        Wall-clock seconds a sampled controller's sample (an MPC's QP) may take on the event
        loop: a controller whose samples take longer computes them in a worker thread, so that
        no other session waits for it (`vcl.sessions.pacer.Sampler`).
    max_sessions
        Sessions (connected or in their grace period) one process accepts. With the engine's
        history limit (`vcl.engine.EngineSettings.max_cells`: 7.2 million numbers, 58 MB, two
        hours of the DC motor at 100 samples a second) this bounds the server's memory: 300
        sessions that all record to their limit need about 17 GB.
    analysis_processes
        Processes that compute the Analysis tab (0: threads of the server process, where a
        large plant's analysis would hold the interpreter lock for seconds).
    redis
        URL of the Redis server (``redis://127.0.0.1:6379/0``) where sessions checkpoint, so
        that a reload reaches its session on any worker or host (docs/deploy.md). None: each
        process keeps its sessions to itself.
    checkpoint_every
        Seconds between two checkpoints of a session in Redis: what a worker that dies loses
        at most.
    allowed_origins
        Origins besides the page's own (``https://lab.example.org``; ``*``: any) whose pages may
        open the websocket: needed behind a proxy that rewrites the Host header.
    evict_after
        When the server is full, a session whose tab closed this many seconds ago gives its slot
        to a new one (otherwise it is kept for ``grace_period``).
    hello_timeout
        Seconds a connection may take to send its HTTP request, and then its ``hello``.
    max_header_bytes
        Bound of an HTTP request's line and headers together (larger: 400 and closed).
    native_code
        Build the periods of a structure that a class shares (8 sessions or more in one batch)
        as native code with the machine's C compiler, in the background: some 3x faster than
        CasADi's virtual machine, and checked to give the same bits (`vcl.native`). Off, or
        without a compiler, the virtual machine computes everything.
    cache_dir
        Where the native libraries are kept, so that a restart or another worker loads them
        at once.
    default_plant, default_controller
        Module a new session starts with (the first registered when absent).
    locks
        Instructor locks (`Locks`): the lab they stand for is served at ``/``
        (`vcl.labs.lab_from_locks`).
    labs
        A folder of lab files (``vcl serve --labs DIR``): each is served at ``/lab/NAME/`` and
        ``/`` lists them (`vcl.labs.LabStore`). Not together with ``locks``.
    instructor_token
        The token of the instructor's link (``/?instructor=TOKEN``), whose page may broadcast
        to the class; ``vcl serve`` makes one and prints the link when it is not set.
    """

    model_config = SettingsConfigDict(env_prefix="VCL_", env_nested_delimiter="__",
                                      extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    plugins: list[Path] = Field(default_factory=list)
    grace_period: float = Field(60.0, ge=0)
    max_message_bytes: int = Field(16 * 1024, ge=256)
    rate: float = Field(60.0, gt=0)
    burst: int = Field(120, ge=1)
    send_queue_bytes: int = Field(512 * 1024, ge=16 * 1024)
    tick_budget: float = Field(0.02, gt=0)
    fast_share: float = Field(0.3, gt=0, le=1)
    step_budget: float = Field(0.001, gt=0)
    max_sessions: int = Field(300, ge=1)
    analysis_processes: int = Field(1, ge=0, le=64)
    redis: str | None = None
    checkpoint_every: float = Field(1.0, gt=0)
    evict_after: float = Field(5.0, ge=0)
    allowed_origins: list[str] = Field(default_factory=list)
    hello_timeout: float = Field(5.0, gt=0)
    max_header_bytes: int = Field(16 * 1024, ge=1024)
    native_code: bool = True
    cache_dir: Path = Path("~/.cache/vcl")
    default_plant: str = "dc_motor"
    default_controller: str = "pid"
    log_level: str = "info"
    locks: Locks = Field(default_factory=Locks)
    labs: Path | None = None
    instructor_token: str | None = Field(None, min_length=8)


@lru_cache
def get_settings() -> Settings:
    """The settings from the environment, read once."""
    return Settings()
