"""``vcl tune pi2 --K 1 --tau 10 --theta 2.5 --scheme 3 [--json]``: the ITAE-optimal PI² tuning."""

from __future__ import annotations

import argparse
import json
import sys

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "tune",
        help="ITAE-optimal tuning of a controller for an FOPDT plant (pi2: chapter 3)",
        description="Minimise the ITAE of the unit-ramp response of K e^(-theta s)/(tau s + 1) "
        "under a PI² controller by Nelder-Mead from Table 3-1, and print the optimum beside the "
        "correlation. --json prints one object whose 'params' use the controller's parameter "
        "names, for `vcl run --set`.",
    )
    p.add_argument("controller", choices=("pi2",), help="controller to tune")
    p.add_argument("--K", type=float, required=True, help="plant gain")
    p.add_argument("--tau", type=float, required=True, help="time constant in s")
    p.add_argument("--theta", type=float, required=True, help="dead time in s (> 0)")
    p.add_argument("--scheme", type=int, choices=(1, 2, 3, 4), default=3,
                   help="PI² scheme of (3-1)-(3-3) (default 3), or 4: Belanger-Luyben, tuned by "
                   "its own rule as the page's Tune from FOPDT does (the optimiser covers 1-3)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    from ..controllers.pi2.correlations import correlation
    from ..controllers.pi2.itae import itae, optimise

    try:
        if args.tau <= 0:
            raise ValueError("tau: must be positive")
        if args.scheme == 4:
            return _belanger_luyben(args)
        start = correlation(args.scheme, args.K, args.tau, args.theta)
        best = optimise(args.scheme, args.K, args.tau, args.theta, start=start)
    except ValueError as exc:
        print(f"vcl tune: {exc}", file=sys.stderr)
        return 2
    params = {"scheme": args.scheme, **best.params}
    corr = {"scheme": args.scheme, **start}
    if args.scheme == 3:
        corr["tau_i2"] = corr["tau_i1"]
    corr_itae = itae(args.scheme, args.K, args.tau, args.theta, start)
    if args.json:
        _print_json(args, params, best.itae, corr, corr_itae if corr_itae < 1e19 else None,
                    best.nfev, best.seconds)
        return 0
    print(f"PI² scheme {args.scheme} for K = {args.K:g}, tau = {args.tau:g} s, "
          f"theta = {args.theta:g} s (theta/tau = {args.theta / args.tau:.4g})")
    print(f"{'':14}{'optimal':>14}{'Table 3-1':>14}")
    for name in params:
        if name != "scheme":
            print(f"{name:14}{params[name]:>14.6g}{corr[name]:>14.6g}")
    ci = f"{corr_itae:>14.6g}" if corr_itae < 1e19 else f"{'penalised':>14}"
    print(f"{'ITAE':14}{best.itae:>14.6g}{ci}")
    print(f"{best.nfev} simulations in {best.seconds:.2f} s")
    return 0


def _belanger_luyben(args: argparse.Namespace) -> int:
    """Scheme 4: the Belanger-Luyben rule (no ITAE optimum: the optimiser tunes schemes 1-3)."""
    from ..controllers.pi2.correlations import belanger_luyben

    rule = belanger_luyben(args.K, args.tau, args.theta)
    params = {"scheme": 4, **rule}
    if args.json:
        _print_json(args, params, None, params, None, 0, 0.0,
                    note="Belanger-Luyben rule; the ITAE optimiser tunes schemes 1, 2 and 3")
        return 0
    print(f"PI² scheme 4 (Belanger-Luyben) for K = {args.K:g}, tau = {args.tau:g} s, "
          f"theta = {args.theta:g} s (theta/tau = {args.theta / args.tau:.4g})")
    print("from the Belanger-Luyben rule (the ITAE optimiser tunes schemes 1, 2 and 3):")
    for name, value in rule.items():
        print(f"{name:14}{value:>14.6g}")
    return 0


def _print_json(args: argparse.Namespace, params: dict, itae: float | None, corr: dict,
                corr_itae: float | None, nfev: int, seconds: float, **extra: str) -> None:
    """The one JSON object of ``vcl tune pi2 --json`` (its params feed ``vcl run --set``)."""
    print(json.dumps({
        "controller": "pi2",
        "plant": {"K": args.K, "tau": args.tau, "theta": args.theta},
        "ratio": args.theta / args.tau,
        "params": params,
        "itae": itae,
        "correlation": {"params": corr, "itae": corr_itae},
        "nfev": nfev,
        "seconds": seconds,
        **extra,
    }))
