"""CSV and plain-text export of a run, shared by the page's Export button and ``vcl run --out``.

Both formats start with the same ``#`` comment lines (plant, controller, every parameter with its
value and unit, mode, pairing, bias, signals, solver, step size, export time, one legend line per
column), then one header row ``t,<variable>,...`` with the names of `History.table`, then the data.
Both are pure functions of a `Simulation`: they read it and change nothing.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from datetime import UTC, datetime

import numpy as np

from .engine import Simulation
from .recording import RUN_LINE, LabRef, run_file

__all__ = ["to_csv", "to_ascii", "header_lines", "column_info", "export_filename"]


def column_info(sim: Simulation, columns: list[str] | None = None) -> list[dict[str, str]]:
    """Name, label, unit, colour and role of each recorded column (the chart and the legend).

    The set point ``r`` and error ``e`` of a loop take the unit of its process variable.
    """
    by_name: dict[str, dict[str, str]] = {
        "t": {"name": "t", "label": "t", "unit": sim.plant.time_unit, "color": "#000000",
              "role": "time", "description": "Time"}  # in the plant's unit (the CSTR: min)
    }
    p = sim.plant
    # The plant's variables, then what a sampled controller records (an MPC's estimates).
    own = sim.controller.recorded if sim.controller.sampled else ()
    for var in (*p.states, *p.inputs, *p.outputs, *p.derived, *p.disturbances, *own):
        if var.name not in by_name:
            by_name[var.name] = {"name": var.name, "label": var.label, "unit": var.unit,
                                 "color": var.color, "role": var.role,
                                 "description": var.description}
    outputs = {v.name: v for v in p.outputs}
    for (_, pv), (rn, en) in zip(sim.loops, sim._loop_names(), strict=True):
        out = outputs.get(pv)
        unit = out.unit if out is not None else ""
        label = out.label if out is not None else pv
        suffix = "" if rn == "r" else f" ({label})"
        by_name[rn] = {"name": rn, "label": f"r{suffix}", "unit": unit, "color": "#7f7f7f",
                       "role": "setpoint", "description": f"Set point of {pv}"}
        by_name[en] = {"name": en, "label": f"e{suffix}", "unit": unit, "color": "#bcbd22",
                       "role": "error", "description": f"Error r - {pv}"}
    names = columns if columns is not None else sim.columns()
    return [by_name.get(n, {"name": n, "label": n, "unit": "", "color": "#7f7f7f",
                            "role": "other", "description": ""}) for n in names]


def _num(v: float) -> str:
    return f"{v:.10g}"


def header_lines(sim: Simulation, now: datetime | None = None,
                 lab: Sequence[str] = (), run_lab: LabRef | None = None) -> list[str]:
    """The ``#`` comment lines that open both export formats; ``lab``: the session's lab lines
    (`vcl.labs.export_lines`, without their ``# ``); ``run_lab``: the lab its run file names."""
    now = now or datetime.now(UTC)
    p, c = sim.plant, sim.controller
    lines = [
        "# VCL (virtual control laboratory) export",
        *(f"# {line}" for line in lab),
        f"# plant: {p.name} ({p.title})",
        f"# controller: {c.name} ({c.title})",
    ]
    for where, decl, values in (("plant", p.parameters, p.params),
                                ("controller", c.parameters, c.params)):
        for par in decl:
            # A controller's time parameters are in the plant's unit of time (as on the page).
            u = p.time_unit if where == "controller" and par.unit == "s" else par.unit
            unit = f" {u}" if u else ""
            note = f" ({par.description})" if par.description else ""
            lines.append(f"# {where} parameter: {par.name} = {_num(values[par.name])}{unit}{note}")
    loop = "closed loop" if sim.mode == "auto" else "open loop"
    lines.append(f"# mode: {sim.mode} ({loop})")
    st_ = sim.structure
    if st_.square:
        lines.append("# pairing: " + ", ".join(f"{mv} -> {pv}" for mv, pv in sim.loops))
    else:
        lines.append(f"# structure: MVs {', '.join(st_.mvs)}; CVs {', '.join(st_.cvs)}")
    count, worst = sim.overruns
    if count:
        lines.append(f"# controller overruns: {count} samples took longer than the sample time "
                     f"(worst {_num(worst)} s); the last MV was held at each, so this run "
                     "depends on the machine's load")
    lines.append("# bias: " + ", ".join(f"{k} = {_num(v)}" for k, v in sim.bias.items()))
    for target, sig in sim.signals.items():
        lines.append(f"# signal {target}: {sig.describe()}")
    st = sim.settings
    tu = p.time_unit  # simulated time is in the plant's unit
    lines.append(f"# solver: {st.table.name}, fixed step dt = {_num(st.dt)} {tu}, one sample "
                 f"every {st.record_every} steps ({_num(st.dt * st.record_every)} {tu})")
    lines.append(f"# exported: {now.isoformat(timespec='seconds')}")
    if sim.events:
        # The values above are those at export time; the run may have started with others.
        lines.append("# changes during the run (the values above are those at export time):")
        lines += [f"# at t = {_num(t)} {tu}: {text}" for t, text in sim.events]
    # The run as a run file (vcl.recording): `vcl replay` and the page replay an export too.
    lines.append(f"# {RUN_LINE}{run_file(sim, run_lab).model_dump_json()}")
    columns = sim.history.all_columns()
    for info in column_info(sim, columns):
        unit = f" [{info['unit']}]" if info["unit"] else ""
        lines.append(f"# column {info['name']}: {info['label']}{unit}, colour {info['color']}"
                     + (f", {info['description']}" if info["description"] else ""))
    if sim.history.rows == 0:
        lines.append("# no samples recorded yet")
    return lines


def to_csv(sim: Simulation, now: datetime | None = None, lab: Sequence[str] = (),
           run_lab: LabRef | None = None) -> str:
    """The run as CSV: header comments, the header row, then the data (NaN as an empty cell).

    Parameters
    ----------
    sim
        The simulation to export (not changed).
    now
        Export time written in the header; the current UTC time when omitted.
    lab
        Lines that say which lab the run belongs to (`vcl.labs.export_lines`).
    run_lab
        The lab its run file names (`vcl.recording.LabRef`).
    """
    cols, data = sim.history.table()
    buf = io.StringIO()
    buf.write("\n".join(header_lines(sim, now, lab, run_lab)) + "\n")
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(cols)
    # NaN marks a column that did not exist in that part of the run (r and e in Manual).
    writer.writerows(["" if not math.isfinite(v) else _num(v) for v in row]
                     for row in data.tolist())
    return buf.getvalue()


def to_ascii(sim: Simulation, now: datetime | None = None, width: int = 15,
             lab: Sequence[str] = (), run_lab: LabRef | None = None) -> str:
    """The run as fixed-width text columns (the same header comments; NaN written as ``nan``)."""
    cols, data = sim.history.table()
    out = io.StringIO()
    out.write("\n".join(header_lines(sim, now, lab, run_lab)) + "\n")
    width = max(width, max((len(c) for c in cols), default=0) + 1)
    out.write("".join(c.rjust(width) for c in cols).rstrip() + "\n")
    fmt = f"%{width}.8g"
    if data.size:
        # numpy writes "nan" for missing values, which numpy.loadtxt and most tools read back.
        np.savetxt(out, data, fmt=fmt, delimiter="")
    return out.getvalue()


def export_filename(sim: Simulation, fmt: str, now: datetime | None = None) -> str:
    """``vcl-<plant>-<UTC time>.csv`` (or ``.txt`` for the ASCII variant)."""
    now = now or datetime.now(UTC)
    stamp = now.astimezone(UTC).strftime("%Y%m%dT%H%M%SZ")
    return f"vcl-{sim.plant.name}-{stamp}.{'csv' if fmt == 'csv' else 'txt'}"
