"""Fuzzing the websocket (issue 13): a seeded, bounded stream of malformed and hostile messages
against the real server.

Each message is a valid one broken in one known way (a field of the wrong kind or out of its
range, a non-finite number, an unknown or missing field, an unknown type, a name the server does
not know, a parameter beyond its declared range), or not a message at all (random text or bytes,
JSON that is not an object, nesting thousands deep). Every one must be answered with an error
naming the broken field; every message received must be JSON without NaN or Infinity
(`strict_loads`); the connection must stay open; and at the end the session's history and
configuration must be exactly what they were before the first message.

Seeded (hypothesis with ``derandomize=True``): the same messages on every run, so a failure is
reproducible; about 3,000 messages in some 15 s.
"""

from __future__ import annotations

import json
import string
from collections import Counter
from typing import Any

import pytest
from conftest import LabClient, start_server
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

pytestmark = pytest.mark.slow

EXAMPLES = 3000
COUNTS: Counter[str] = Counter()

# A valid message of every type the fuzzer breaks, and the kind of each of its fields.
BASES: dict[str, dict[str, Any]] = {
    "set_params": {"type": "set_params", "target": "plant", "values": {"J": 0.01}},
    "set_plant": {"type": "set_plant", "name": "dc_motor"},
    "set_controller": {"type": "set_controller", "name": "pid"},
    "set_mode": {"type": "set_mode", "mode": "manual"},
    "set_pairing": {"type": "set_pairing", "pairing": [["V", "omega"]]},
    "set_bias": {"type": "set_bias", "mv": "V", "value": 0.0},
    "set_signal": {"type": "set_signal", "target": "setpoint:omega",
                   "signal": {"kind": "step", "amplitude": 0.0, "period": 1.0, "duty": 0.5}},
    "set_setpoint": {"type": "set_setpoint", "value": 0.0},
    "set_speed": {"type": "set_speed", "factor": 1.0},
    "history": {"type": "history", "t0": 0.0, "t1": 1.0, "max_points": 100},
    "analyse": {"type": "analyse"},
    "action": {"type": "action", "name": "x"},
}
REQUIRED = {"set_params": ["target", "values"], "set_plant": ["name"],
            "set_controller": ["name"], "set_mode": ["mode"], "set_pairing": ["pairing"],
            "set_bias": ["mv", "value"], "set_signal": ["target", "signal"],
            "set_setpoint": ["value"], "set_speed": ["factor"], "history": ["t0", "t1"],
            "action": ["name"]}
# field path -> kind; the invalid values of each kind are below.
FIELDS: dict[str, dict[str, str]] = {
    "set_params": {"target": "literal", "values.J": "float"},
    "set_plant": {"name": "name"},
    "set_controller": {"name": "name"},
    "set_mode": {"mode": "literal"},
    "set_bias": {"mv": "str", "value": "float"},
    "set_signal": {"target": "target", "signal.kind": "literal", "signal.amplitude": "float",
                   "signal.period": "positive", "signal.duty": "fraction"},
    "set_setpoint": {"value": "float"},
    "set_speed": {"factor": "speed"},
    "history": {"t0": "float", "t1": "float", "max_points": "points"},
    "action": {"name": "name"},
}

DEEP = 3000
NOT_FINITE = ["NaN", "Infinity", "-Infinity", "1e999", "-1e400"]
_junk = st.one_of(st.text(max_size=20), st.booleans(), st.none(), st.lists(st.integers(),
                  max_size=3), st.dictionaries(st.text(max_size=5), st.integers(), max_size=2),
                  st.just(f"@RAW@{'[' * DEEP}{']' * DEEP}"))
_not_number = _junk.filter(lambda v: not isinstance(v, int | float) or isinstance(v, bool))
_raw_not_finite = st.sampled_from(NOT_FINITE).map(lambda t: f"@RAW@{t}")

INVALID = {
    "float": st.one_of(_not_number, _raw_not_finite),
    "positive": st.one_of(_not_number, _raw_not_finite, st.floats(max_value=0, allow_nan=False)),
    "fraction": st.one_of(_not_number, _raw_not_finite,
                          st.floats(min_value=1.0001, max_value=1e300),
                          st.floats(max_value=-1e-6, min_value=-1e300)),
    "speed": st.one_of(_not_number, _raw_not_finite, st.floats(max_value=-1e-9, min_value=-1e9),
                       st.floats(min_value=1000.001, max_value=1e300),
                       st.floats(min_value=1e-9, max_value=0.0099)),
    "points": st.one_of(_not_number, _raw_not_finite, st.integers(max_value=9),
                        st.integers(min_value=20001),
                        st.floats(allow_nan=False, allow_infinity=False).filter(
                            lambda f: not f.is_integer())),
    "literal": st.one_of(st.text(max_size=12).filter(
        lambda s: s not in ("plant", "controller", "manual", "auto", "constant", "step", "ramp",
                            "sine", "square", "pulse", "sawtooth")), st.integers(), st.none()),
    "str": st.one_of(st.integers(), st.none(), st.booleans(), st.lists(st.text(), max_size=2)),
    "name": st.one_of(st.integers(), st.none(), st.just(""), st.text(min_size=65, max_size=80)),
    "target": st.one_of(st.integers(), st.none(), st.text(max_size=20).filter(
        lambda s: s not in ("setpoint:omega", "mv:V", "disturbance:TL"))),
}
_key = st.text(alphabet=string.ascii_letters + "_", min_size=1, max_size=12)
# Every field name of the protocol: an "unknown" field must be none of them.
KNOWN = {"type", "session", "target", "values", "name", "mode", "pairing", "mv", "value",
         "signal", "pv", "factor", "t0", "t1", "max_points", "kind", "amplitude", "offset",
         "period", "duty", "start"}


def _dump(msg: Any) -> str:
    """JSON text of ``msg``; strings ``@RAW@...`` become raw tokens (NaN, 1e999, deep lists)."""
    text = json.dumps(msg)
    while '"@RAW@' in text:
        start = text.index('"@RAW@')
        end = text.index('"', start + 1)
        text = text[:start] + text[start + 6:end] + text[end + 1:]
    return text


def _set(msg: dict[str, Any], path: str, value: Any) -> None:
    *parents, last = path.split(".")
    for p in parents:
        msg = msg[p]
    msg[last] = value


@st.composite
def bad_field(draw: st.DrawFn) -> tuple[str, set[str], str]:
    kind = draw(st.sampled_from(sorted(FIELDS)))
    path = draw(st.sampled_from(sorted(FIELDS[kind])))
    msg = json.loads(json.dumps(BASES[kind]))
    value = draw(INVALID[FIELDS[kind][path]])
    _set(msg, path, value)
    # A name of the right shape the server does not know is refused by the session, which
    # names the same field; a set_signal target may fail its pattern or be unknown: "target".
    return _dump(msg), {path}, "wrong value"


@st.composite
def extra_field(draw: st.DrawFn) -> tuple[str, set[str], str]:
    kind = draw(st.sampled_from(sorted(BASES)))
    msg = json.loads(json.dumps(BASES[kind]))
    key = draw(_key.filter(lambda k: k not in KNOWN))
    if kind == "set_signal" and draw(st.booleans()):
        msg["signal"][key] = 1
        return _dump(msg), {f"signal.{key}"}, "unknown field"
    msg[key] = draw(_junk)
    return _dump(msg), {key}, "unknown field"


@st.composite
def missing_field(draw: st.DrawFn) -> tuple[str, set[str], str]:
    kind = draw(st.sampled_from(sorted(REQUIRED)))
    field = draw(st.sampled_from(REQUIRED[kind]))
    msg = {k: v for k, v in BASES[kind].items() if k != field}
    return _dump(msg), {field}, "missing field"


@st.composite
def bad_type(draw: st.DrawFn) -> tuple[str, set[str], str]:
    value = draw(st.one_of(st.text(max_size=20).filter(lambda s: s not in BASES and s not in (
        "hello", "run", "stop", "clear", "ping")), st.integers(), st.none(), st.booleans()))
    body = {"type": value, **draw(st.dictionaries(_key, st.integers(), max_size=3))}
    if draw(st.booleans()):
        body.pop("type")
    return _dump(body), {"type"}, "bad type"


@st.composite
def not_a_message(draw: st.DrawFn) -> tuple[str | bytes, set[str], str]:
    raw = draw(st.one_of(
        st.text(max_size=200).filter(lambda s: not _is_object(s)),
        st.binary(max_size=200).filter(lambda b: not _is_object(b)),
        st.sampled_from(["[]", "5", "null", '"hello"', "[" * DEEP + "]" * DEEP, "{" * DEEP,
                         '{"type": "ping", "x": ' + "[" * DEEP + "]" * DEEP + "}",
                         '{"type": "set_bias", "mv": "V", "value": 1} trailing']),
    ))
    return raw, {"message"}, "not a message"


def _is_object(raw: str | bytes) -> bool:
    try:
        return isinstance(json.loads(raw), dict)
    except (ValueError, RecursionError):
        return False


@st.composite
def refused_by_the_session(draw: st.DrawFn) -> tuple[str, set[str], str]:
    """Well-formed messages the session must refuse, changing nothing."""
    case = draw(st.sampled_from(["param", "range", "plant", "controller", "mv", "pv", "pairing",
                                 "history", "action", "hello"]))
    name = draw(_key.filter(lambda k: k not in ("J", "b", "K", "R", "L", "Kc", "tau_i", "tau_d",
                                                "integral", "derivative", "N", "u_min", "u_max",
                                                "V", "omega", "theta")))
    if case == "param":
        target = draw(st.sampled_from(["plant", "controller"]))
        return (_dump({"type": "set_params", "target": target, "values": {name: 1.0}}),
                {f"{target}.{name}"}, "unknown parameter")
    if case == "range":  # beyond the declared range (catalog: J in [1e-4, 1], N in [1, 1000])
        target, param, lo, hi = draw(st.sampled_from([("plant", "J", 1e-4, 1.0),
                                                      ("controller", "N", 1.0, 1000.0)]))
        value = draw(st.one_of(st.floats(min_value=hi * 1.01, max_value=1e300),
                               st.floats(max_value=lo * 0.99, min_value=-1e300)))
        return (_dump({"type": "set_params", "target": target, "values": {param: value}}),
                {f"{target}.{param}"}, "out of range")
    msg, field = {
        "plant": ({"type": "set_plant", "name": name}, "name"),
        "controller": ({"type": "set_controller", "name": name}, "name"),
        "mv": ({"type": "set_bias", "mv": name, "value": 1.0}, "mv"),
        "pv": ({"type": "set_setpoint", "pv": name, "value": 1.0}, "pv"),
        "pairing": ({"type": "set_pairing", "pairing": [["V", name]]}, "pairing"),
        "history": ({"type": "history", "t0": 5.0, "t1": 1.0}, "t1"),
        "action": ({"type": "action", "name": name}, "name"),
        "hello": ({"type": "hello", "session": None}, "type"),
    }[case]
    return _dump(msg), {field}, "refused by the session"


MESSAGES = st.one_of(bad_field(), extra_field(), missing_field(), bad_type(), not_a_message(),
                     refused_by_the_session())


def _snapshot(client: LabClient) -> tuple[dict[str, Any], dict[str, Any]]:
    """The session's whole history and the parts of its state a message could change."""
    history = client.request({"type": "history", "t0": 0.0, "t1": 1e9, "max_points": 20000},
                             kind="history")
    state = client.request({"type": "stop"}, kind="state")
    keep = ("plant", "controller", "plant_params", "controller_params", "mode", "pairing",
            "bias", "signals", "speed", "epoch", "rows")
    return ({k: history[k] for k in ("columns", "rows", "epoch")},
            {k: state.get(k) for k in keep})


@pytest.fixture(scope="module")
def fuzz_client():
    # The rate limit is not under test here: every message must reach validation.
    with start_server(env={"VCL_RATE": "1000000", "VCL_BURST": "1000000"}) as url:
        client = LabClient(url)
        client.request({"type": "set_mode", "mode": "auto"})
        client.request({"type": "set_signal", "target": "setpoint:omega",
                        "signal": {"kind": "step", "amplitude": 1.0, "start": 0.1}})
        client.request({"type": "run"})
        client.wait("frame")
        client.collect(1.0)
        client.request({"type": "stop"})
        # The analyses the setup asked for come from another process (the first one waits for
        # it to start): let them arrive before the fuzzing counts replies.
        client.wait("analysis", timeout=60)
        client.collect(1.5)
        before = _snapshot(client)
        assert before[0]["rows"], "no history recorded to guard"
        yield client, before
        client.close()


@settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                 HealthCheck.filter_too_much])
@given(case=MESSAGES)
def _fuzz_one(client: LabClient, case: tuple[str | bytes, set[str], str]) -> None:
    raw, fields, category = case
    COUNTS[category] += 1
    if "[" * DEEP in str(raw):
        fields = fields | {"message"}  # nesting past the parser's limit: the JSON is refused
    client.send(raw)
    reply = client.wait("error", timeout=10)
    assert reply["field"] in fields, f"{category}: {raw[:200]!r} -> {reply}"
    assert reply["message"], reply
    # A ping after it is answered next: one error per message, nothing left half-done.
    client.send({"type": "ping"})
    assert client.recv()["type"] == "pong"


def test_fuzzed_messages_are_refused_and_change_nothing(fuzz_client) -> None:
    client, before = fuzz_client
    client.messages.clear()
    _fuzz_one(client)
    received = len(client.messages)
    after = _snapshot(client)
    print(f"{sum(COUNTS.values())} fuzzed messages ({dict(COUNTS)}), {received} replies, "
          "all strict JSON")
    assert sum(COUNTS.values()) >= 0.9 * EXAMPLES
    assert after[0] == before[0], "a refused message changed the recorded history"
    assert after[1] == before[1], "a refused message changed the session"
