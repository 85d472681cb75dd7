"""Console output of the command line: aligned text tables with joint names and units, and
progress bars that stay off a log.

Tables show errors in mrad (revolute joints) or mm (prismatic), converted from the SI
values (rad, m) that the JSON output and the result files keep. Progress bars are drawn on
stderr only when it is a terminal, and are cleared before an error is printed there
(:func:`close_bars`), so an error never shares a line with a bar.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["error_unit", "table", "metrics_tables", "task_space_table", "sweep_tables", "after_settle", "owned_files",
           "files_text", "inertia_units", "tune_text", "Progress", "close_bars", "stderr_is_terminal"]

_OPEN: list["Progress"] = []  # bars drawn now (cleared by close_bars before an error)


def error_unit(kind: str) -> str:
    """Display unit of a tracking error on a joint of ``kind``: mm for "prismatic", else
    mrad (both are 1e3 times the SI value)."""
    return "mm" if kind == "prismatic" else "mrad"


def _num(x: Any, scale: float = 1e3) -> str:
    """``x`` (SI) times ``scale`` with 4 significant digits; "n/a" for no value."""
    if x is None:
        return "n/a"
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return str(x)
    return f"{x * scale:.4g}"


def _value(v: Any) -> str:
    """A swept value as typed on the command line."""
    return f"{v:g}" if isinstance(v, float) else str(v)


def table(header: Sequence[str], rows: Iterable[Sequence[str]], *, left: int = 1,
          indent: str = "  ") -> str:
    """An aligned text table: the first ``left`` columns left-aligned (names), the others
    right-aligned (numbers), a dashed rule under the header."""
    rows = [list(map(str, r)) for r in rows]
    widths = [max([len(h), *(len(r[i]) for r in rows)]) for i, h in enumerate(header)]

    def line(cells: Sequence[str]) -> str:
        return indent + "  ".join(c.ljust(w) if i < left else c.rjust(w)
                                  for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    return "\n".join([line(header), line(["-" * w for w in widths]), *map(line, rows)])


def _notes(rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """One line per diverged or failed run: ``name: DIVERGED: ...``."""
    out = []
    for name, m in rows.items():
        if m.get("error"):
            out.append(f"  {name}: failed: {m['error']}")
        elif m.get("diverged"):
            out.append(f"  {name}: DIVERGED: {m.get('divergence', '')}".rstrip(": "))
    return out


def metrics_tables(title: str, joints: Sequence[str], kinds: Sequence[str],
                   rows: Mapping[str, Mapping[str, Any]]) -> str:
    """Max |e| and RMS e per joint (rows, with the unit) per controller (columns) from
    ``rows`` = {controller: {"max_abs_error": [...], "rms_error": [...], ...}} in SI; a
    diverged run's column is marked ``*`` and explained under the tables."""
    names = [f"{n}*" if m.get("diverged") or m.get("error") else n for n, m in rows.items()]
    units = [error_unit(k) for k in kinds]
    out = [title]
    for key, label in (("max_abs_error", "max |e|"), ("rms_error", "RMS e")):
        body = [[j, u, *(_num((m.get(key) or [None] * len(joints))[i]) for m in rows.values())]
                for i, (j, u) in enumerate(zip(joints, units))]
        out += [f"{label} per joint", table(["joint", "unit", *names], body, left=2)]
    out += task_space_table(rows)
    notes = _notes(rows)
    if notes:
        out += ["* diverged or failed (metrics up to that point):", *notes]
    source = next((m["settle_source"] for m in rows.values() if m.get("settle_source")), None)
    if source:
        out.append(f"  {source}")
    return "\n".join(out)


def task_space_table(rows: Mapping[str, Mapping[str, Any]]) -> list[str]:
    """The errors at the tool (``task_space`` of each row, an end-effector reference): max and
    RMS position error in mm and max orientation error in mrad per controller, and the IK
    residual of the reference; [] when no row has them."""
    have = {n: m["task_space"] for n, m in rows.items() if isinstance(m.get("task_space"), dict)}
    if not have:
        return []
    first = next(iter(have.values()))
    body = [[label, unit, *(_num(ts.get(key), 1.0) for ts in have.values())] for key, label, unit in (
        ("max_position_error_mm", "max |e_p|", "mm"), ("rms_position_error_mm", "RMS e_p", "mm"),
        ("max_orientation_error_mrad", "max |e_R|", "mrad"))]
    out = [f"at the tool (frame {first.get('frame')}, forward kinematics of q vs q_d)",
           table(["error", "unit", *have], body, left=2)]
    ik = first.get("ik")
    if isinstance(ik, dict):
        out.append(f"  IK of the reference: max residual {ik.get('max_position_residual_m', 0):.2g} m"
                   f" / {ik.get('max_orientation_residual_rad', 0):.2g} rad at the nodes, "
                   f"{ik.get('max_interpolation_error_m', 0):.2g} m between them "
                   f"(grid {ik.get('grid_step', 0):g} s)")
    return out


def sweep_tables(data: Mapping[str, Any]) -> str:
    """The runs of a sweep: one row per run, the swept values as columns, then max |e|
    (and in a second table RMS e) with one column per joint (the unit in the title, or in
    each header ``joint (unit)`` when joint kinds differ); a
    run that diverged or failed has its status in a last column."""
    joints = list(data.get("joints") or [])
    kinds = list(data.get("joint_types") or [])
    kinds += ["revolute"] * (len(joints) - len(kinds))
    keys, runs = list(data.get("params") or []), list(data.get("runs") or [])
    units = [error_unit(k) for k in kinds[:len(joints)]]
    same = len(set(units)) == 1  # one unit: in the title, not in every column
    heads = list(joints) if same else [f"{j} ({u})" for j, u in zip(joints, units)]
    status = [("failed: " + str(r["error"])) if r.get("error") else
              ("DIVERGED: " + str(r.get("divergence", ""))).rstrip(": ") if r.get("diverged")
              else "ok" for r in runs]
    last = ["status"] if any(s != "ok" for s in status) else []
    out = [f"sweep of controller {data.get('controller')} on {data.get('scenario')}: "
           f"{len(runs)} run{'s' * (len(runs) != 1)}"]
    for key, label in (("max_abs_error", "max |e|"), ("rms_error", "RMS e")):
        body = []
        for r, s in zip(runs, status):
            vals = r.get(key) or [None] * len(joints)
            body.append([*(_value(r["params"].get(k)) for k in keys),
                         *(_num(v) for v in vals), *([s] if last else [])])
        title = f"{label} per joint" + (f" ({units[0]})" if same else "")
        out += [title, table([*keys, *heads, *last], body, left=len(keys))]
    return "\n".join(out)


def after_settle(settle: float) -> str:
    """Where the error metrics start: " after the first S s" or " over the whole run"."""
    return f" after the first {settle:g} s" if settle > 0 else " over the whole run"


def owned_files(out: Path, patterns: Sequence[str]) -> list[str]:
    """The files of ``out`` a command owns (``patterns``) and wrote (listed in the folder's
    manifest, where it has one: a user's ``result_mine.npz`` is not listed), sorted."""
    import fnmatch

    from .outdir import read_manifest

    listed = read_manifest(out)
    return sorted(p.name for p in out.iterdir()
                  if any(fnmatch.fnmatchcase(p.name, pat) for pat in patterns)
                  and (listed is None or p.name in listed))


def files_text(out: Path, files: Sequence[str]) -> str:
    """``outputs in DIR: a, b, ...`` with the figures counted, not listed."""
    from .exports import PLOT_STEMS

    figs = [f for f in files if f.split(".")[0] in (*PLOT_STEMS, "sweep") and not
            f.endswith(".json")]
    rest = [f for f in files if f not in figs]
    exts = sorted({f.rsplit(".", 1)[-1] for f in figs})
    return (f"outputs in {out}: {', '.join(rest)}" +
            (f", {len(figs)} figure files ({', '.join(exts)})" if figs else ", no figures"))


def inertia_units(robot: Any) -> list[str]:
    """Unit of M_bar (and the eq. 20 bound) per joint: command unit per acceleration."""
    kinds = robot.joint_kinds
    if robot.actuator.kind == "torque":  # the command is the joint effort
        return ["kg*m^2" if k != "prismatic" else "kg" for k in kinds]
    return [f"{robot.actuator.unit}*s^2/{'m' if k == 'prismatic' else 'rad'}" for k in kinds]


def tune_text(d: Mapping[str, Any]) -> str:
    """`tune`'s text: the Hsia margin reached and, per joint, M_bar and the eq. 20 bound with
    their unit (``d`` is tune's JSON)."""
    h = d["hsia"]
    head = (f"{d['robot']}: M_bar for a Hsia margin of at most {d['target']:g} over "
            f"{h['samples']} configurations: ||I - M_u^-1 M_bar|| = {h['norm']:.3f} "
            f"({'< 1, stable' if h['stable'] else '>= 1, NOT shown stable'}), spectral radius "
            f"{h['spectral_radius']:.3f}; eq. 20 bound at gamma = {d['gamma']:g} rad/s, "
            f"L = {d['period']:g} s")
    rows = [[j, f"{m:.4g}", f"{b:.4g}", u] for j, m, b, u in
            zip(d["joints"], d["mbar"], d["eq20_bound"], d["mbar_units"])]
    return head + "\n" + table(["joint", "M_bar", "eq. 20 bound", "unit"], rows)


def stderr_is_terminal() -> bool:
    """Whether stderr is a terminal (progress bars are drawn only there)."""
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # replaced or closed stream
        return False


class Progress:
    """A tqdm bar on stderr, created at the first update (an error found before the first
    run is then the only line on stderr) and only when stderr is a terminal and not
    ``quiet``; ``set`` takes the work done out of ``total``."""

    def __init__(self, quiet: bool, desc: str) -> None:
        self.enabled = not quiet and stderr_is_terminal()
        self.desc = desc
        self.bar: Any = None

    def set(self, n: float, total: float = 1.0, postfix: str | None = None) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.desc, leave=False, file=sys.stderr)
            _OPEN.append(self)
        self.bar.total, self.bar.n = total, n
        if postfix is not None:
            self.bar.set_postfix_str(postfix, refresh=False)
        self.bar.refresh()

    def close(self) -> None:
        """Clear the bar from its line (leave=False) and forget it."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self in _OPEN:
            _OPEN.remove(self)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def close_bars() -> None:
    """Clear every bar still drawn (called before an error is printed on stderr)."""
    for bar in list(_OPEN):
        bar.close()
