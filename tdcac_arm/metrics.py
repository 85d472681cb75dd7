"""Run metrics records: :class:`Metrics` (per-joint tracking metrics) and its HTML view,
:func:`summary_row` (one run's row in ``compare`` and ``sweep`` output) and
:func:`divergence_info` (the divergence keys every report adds), with the small HTML
helpers they share with tdcac_arm.result. Computing the metrics of a run is
:meth:`tdcac_arm.result.Result.metrics`; this module does not import tdcac_arm.result.
"""

from __future__ import annotations

import html
from dataclasses import dataclass
from typing import Any

from .errors import DivergenceError

__all__ = ["Metrics", "summary_row", "divergence_info"]


@dataclass(frozen=True)
class Metrics:
    """Per-joint tracking metrics (lists, one entry per joint, SI units).

    max_abs_error / rms_error: after ``settle`` s, rad or m; reversal_max_error: max |e|
    within ``window`` s of a velocity reversal of the reference; effort_rms: RMS applied
    joint torque (N*m or N); command_total_variation: sum |u_k - u_{k-1}| of the applied
    command (chatter), command units. A run with no logged sample (it diverged at t = 0),
    or a diverged run with none after ``settle``, has None for every value and
    ``null_reason`` saying why; a joint whose reference has no velocity reversal (after
    ``settle``) has None as its reversal_max_error, ``null_reason`` naming it. A diverged
    run's metrics cover only the samples before the divergence (the diverging sample is
    not logged): ``coverage`` says so. The divergence itself is the Result's
    ``diverged``; reports add it with :func:`divergence_info`.
    """

    joints: list[str]
    max_abs_error: list[float | None]
    rms_error: list[float | None]
    reversal_max_error: list[float | None]
    effort_rms: list[float | None]
    command_total_variation: list[float | None]
    settle: float
    window: float
    diverged: bool
    null_reason: str | None = None
    coverage: str | None = None

    def to_dict(self) -> dict:
        """Plain data; ``null_reason`` and ``coverage`` only when set."""
        d = dict(self.__dict__)
        for k in ("null_reason", "coverage"):
            if d[k] is None:
                del d[k]
        return d

    def _repr_html_(self) -> str:
        """Jupyter's view: one row per joint, every metric in SI units (a Metrics record does
        not know the joints' kinds: rad or m, N*m or N, command units)."""
        cols = [("max |e|", self.max_abs_error), ("RMS e", self.rms_error),
                ("max |e| near reversals", self.reversal_max_error),
                ("RMS effort", self.effort_rms), ("command TV", self.command_total_variation)]
        head = "".join(f"<th>{_esc(c)}</th>" for c, _ in cols)
        rows = "".join(
            f"<tr><td>{_esc(j)}</td>" + "".join(f"<td>{_num(v[i])}</td>" for _, v in cols)
            + "</tr>" for i, j in enumerate(self.joints))
        note = (f"after t = {self.settle:g} s, reversal window {self.window:g} s; SI units "
                "(error rad or m, effort N·m or N, command TV in command units)")
        extra = "".join(f"<p>{_esc(x)}</p>" for x in (
            "diverged" if self.diverged else None, self.null_reason, self.coverage) if x)
        return (f'<div class="tdcac-metrics"><b>Metrics</b> <small>{_esc(note)}</small>'
                f"<table><thead><tr><th>joint</th>{head}</tr></thead><tbody>{rows}</tbody>"
                f"</table>{extra}</div>")


def divergence_info(diverged: DivergenceError | None) -> dict[str, Any]:
    """``{}`` or, for a diverged run, ``divergence`` (the message) and
    ``divergence_detail`` (``t`` s, ``joint``, ``reason``): the keys every report adds."""
    if diverged is None:
        return {}
    return {"divergence": str(diverged), "divergence_detail": {
        "t": float(diverged.t), "joint": str(diverged.joint), "reason": str(diverged.reason)}}


def summary_row(max_abs_error: list[float | None], rms_error: list[float | None],
                diverged: DivergenceError | None, null_reason: str | None = None,
                **extra: Any) -> dict[str, Any]:
    """One run's row in ``compare`` and ``sweep`` output: max and RMS |e| per joint (rad or
    m), any ``extra`` per-joint metrics, ``diverged`` and, for a diverged run, the
    ``divergence`` text and its ``divergence_detail`` (time, joint, reason); values are None
    with ``null_reason`` when the run has no sample."""
    return {"max_abs_error": max_abs_error, "rms_error": rms_error, **extra,
            "diverged": diverged is not None, **divergence_info(diverged),
            **({"null_reason": null_reason} if null_reason else {})}


def _esc(x: Any) -> str:
    """``x`` as HTML text: quotes escaped too, non-ASCII as character references (the
    output shows right whatever encoding the page declares)."""
    return html.escape(str(x), quote=True).encode("ascii", "xmlcharrefreplace").decode("ascii")


def _num(x: Any) -> str:
    """A number for an HTML table: 4 significant digits, "n/a" for None."""
    return "n/a" if x is None else _esc(f"{float(x):.4g}")
