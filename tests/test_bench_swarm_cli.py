"""`vcl bench --swarm`'s --swarm-* options reach python -m vcl.bench_swarm as its own options
(vcl/commands/bench.py `swarm_argv`), and their defaults are its defaults."""

from __future__ import annotations

from vcl.bench_swarm import parser as swarm_parser
from vcl.cli import build_parser
from vcl.commands.bench import swarm_argv


def _mapped(*argv: str):
    args = build_parser().parse_args(["bench", "--swarm", *argv])
    return swarm_parser().parse_args(swarm_argv(args))


def test_every_swarm_option_reaches_the_swarm_bench():
    got = _mapped("--swarm-n", "50,200", "--swarm-avoid", "2", "--swarm-shape", "2",
                  "--swarm-fixed", "--swarm-settle", "3.5", "--swarm-runs", "2",
                  "--swarm-browser", "100", "--swarm-tab", "Plant", "--json")
    assert (got.n, got.avoid, got.shape, got.fixed, got.settle, got.runs, got.browser, got.tab,
            got.json) == ("50,200", "2", 2, True, 3.5, 2, 100, "Plant", True)


def test_the_defaults_are_the_swarm_bench_defaults():
    assert vars(_mapped()) == vars(swarm_parser().parse_args([]))
