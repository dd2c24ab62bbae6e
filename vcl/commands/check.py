"""``vcl check FILE.py|DIR|NAME``: check plant and controller modules as the server would load them.

Each problem is one line, ``file:line: plant 'name': what is wrong`` (an editor jumps to it);
``--watch`` checks again on every save. Exit status 1 when a module has a problem.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "check", help="check plant and controller modules: problems by file and line "
        "(docs/authoring.md)",
        description="Import each module (a *.py file, a package folder, or every module of a "
        "folder), run the contract checks the server runs at registration, compare a plant's "
        "linear_model with finite differences, run each plant for 10^5 RK steps at its "
        "defaults in Manual and draw its animation in headless Chromium (when there is one). "
        "Every problem is printed as "
        "file:line: name: sentence. Exit status 1 when a module has a problem.")
    p.add_argument("paths", type=Path, nargs="+", metavar="FILE.py|DIR|NAME",
                   help="a module file, a package or plugin folder, or a registered module's "
                   "name (dc_motor)")
    p.add_argument("--watch", action="store_true",
                   help="check again whenever a module file changes (Ctrl-C ends)")
    p.add_argument("--render", action=argparse.BooleanOptionalAction, default=None,
                   help="draw each plant's animation in headless Chromium (default: when a "
                   "Chromium and playwright are found; --no-render skips it)")
    p.add_argument("--steps", type=int, default=None,
                   help="RK steps each plant runs at its defaults (default 100000; 0 skips)")


def _resolve(paths: list[Path]) -> list[Path]:
    """Each path as given, or for a registered module's name (``dc_motor``) the file it was
    loaded from."""
    import re

    from ._common import CommandError

    out = []
    registry = None
    for p in paths:
        if p.exists() or not re.fullmatch(r"[A-Za-z_]\w*", str(p)):
            out.append(p)
            continue
        # A built-in module of that name (plants/dc_motor.py, controllers/pi2/): found
        # without importing every module as the registry's discovery would (seconds).
        from ..registry import builtin_folders

        builtin = [f for d in builtin_folders() for f in (d / f"{p}.py", d / str(p))
                   if f.is_file() or (f / "__init__.py").is_file()]
        if builtin:
            out.append(builtin[0])
            continue
        if registry is None:
            from ..registry import Registry

            registry = Registry.discover()
        origin = (registry.origins.get(("plant", str(p)))
                  or registry.origins.get(("controller", str(p))))
        if origin is None or not Path(origin).exists():
            known = sorted({*registry.plants, *registry.controllers})
            raise CommandError(f"{p}: neither a file or folder nor a registered module "
                               f"(known: {', '.join(known)})")
        out.append(Path(origin))
    return out


def _check_all(paths: list[Path], steps: int | None, render: bool = False,
               renderer: object = None) -> int:
    from ..authoring import RUN_STEPS, check_path

    started = time.perf_counter()
    bad = 0
    for path in paths:
        passed, findings = check_path(path, RUN_STEPS if steps is None else steps, render,
                                      renderer)
        for f in findings:
            print(f)
        for name in passed:
            label, _, note = name.partition(" (note: ")
            print(f"{path}: {label}: OK" + (f" (note: {note}" if note else ""))
        bad += len(findings)
    took = time.perf_counter() - started
    print(f"{'no problems' if not bad else f'{bad} problem' + ('s' if bad > 1 else '')} "
          f"({took:.1f} s)", file=sys.stderr)
    sys.stdout.flush()
    return 1 if bad else 0


def _render_choice(asked: bool | None) -> tuple[bool, str | None]:
    """Whether to draw the animations, and when not, why (a sentence for the output)."""
    if asked is False:
        return False, "animations not drawn: --no-render was given"
    from ..authoring_render import find_chromium

    if find_chromium() is None:
        return False, ("animations not drawn: no Chromium was found (/usr/bin/chromium, "
                       "the PATH, playwright's browsers)")
    import importlib.util

    if importlib.util.find_spec("playwright") is None:
        return False, "animations not drawn: playwright is not installed (pip install 'vcl[test]')"
    return True, None


def run(args: argparse.Namespace) -> int:
    from ..authoring import _may_animate, module_files

    args.paths = _resolve(args.paths)
    render, why = _render_choice(args.render)
    animated = any(_may_animate(f) for p in args.paths for f in module_files(p))
    if why and animated:
        print(why, file=sys.stderr)
    renderer = None
    if render and animated:
        from ..authoring_render import Renderer

        # Started now, so Chromium comes up while the modules import; one for every round
        # of --watch.
        renderer = Renderer()
    try:
        status = _check_all(args.paths, args.steps, render, renderer)
        if not args.watch:
            return status
        from ..authoring import watch

        # Said once the files are noted: a save made on seeing it is a change (a test saves).
        watch(args.paths, lambda: _check_all(args.paths, args.steps, render, renderer),
              ready=lambda: print("watching for changes (Ctrl-C ends)", file=sys.stderr,
                                  flush=True))
        return status
    finally:
        if renderer is not None:
            renderer.close()
