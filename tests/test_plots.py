"""Plot functions (issue 11): they draw into the axes they are given, return the figure,
save only through save_figure, and never switch matplotlib's backend."""

import os
import subprocess
import sys
import textwrap

import matplotlib
import pytest
from matplotlib.figure import Figure

from tdcac_arm.controllers import TDC, TDCAC
from tdcac_arm.simulation import simulate
from tdcac_arm.trajectory import load_trajectory
from tdcac_arm.viz import paper_figures
from tdcac_arm.viz.plots import (plot_comparison, plot_friction, plot_result,
                                 plot_tracking_error, save_figure)


@pytest.fixture(scope="module")
def runs(motor):
    traj = load_trajectory("paper_decaying_sine", 1)
    return {"tdc": simulate(motor, TDC(1, mbar=0.3), traj, 0.5),
            "tdcac": simulate(motor, TDCAC(1, mbar=0.3, gamma=1333.0), traj, 0.5)}


def test_plots_draw_into_the_given_axes(runs):
    backend = matplotlib.get_backend()
    fig = Figure()
    ax = fig.subplots()
    assert plot_tracking_error(runs["tdc"], axes=[ax]) is fig
    assert len(ax.lines) == 1 and ax.get_xlabel() == "t, s" and "tracking error" in ax.get_title()
    assert plot_friction(runs["tdc"], axes=ax) is fig and len(ax.lines) == 2

    fig2 = Figure()
    bars, traces = fig2.subplots(2, 1)
    assert plot_comparison(runs, axes=(bars, traces)) is fig2
    assert len(bars.patches) == 2 and len(traces.lines) == 2

    fig3 = Figure()
    ax3 = fig3.subplots()
    assert paper_figures.plot_compensator_magnitude((10.0, 100.0), ax=ax3) is fig3
    assert len(ax3.lines) == 2
    assert matplotlib.get_backend() == backend


def test_plots_without_axes_make_their_own_figure(runs, tmp_path):
    figs = plot_result(runs["tdcac"])
    assert list(figs) == ["tracking_error", "command_torque", "friction"]
    assert all(isinstance(f, Figure) for f in figs.values())
    assert not list(tmp_path.iterdir())  # plotting writes nothing
    path = save_figure(figs["tracking_error"], tmp_path / "e.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["e.png"]  # atomic: no temp file left


def test_plotting_never_switches_the_backend(tmp_path):
    """In a fresh process on the svg backend (a notebook's would be inline), draw and save
    every kind of figure: the backend is still svg."""
    code = textwrap.dedent(f"""
        import matplotlib
        before = matplotlib.get_backend()
        from tdcac_arm import Robot
        from tdcac_arm.controllers import TDC
        from tdcac_arm.runner import export_plots
        from tdcac_arm.simulation import simulate
        from tdcac_arm.trajectory import load_trajectory
        from tdcac_arm.viz import paper_figures, save_figure
        r = simulate(Robot.load("linear_motor"), TDC(1, mbar=0.3),
                     load_trajectory("paper_decaying_sine", 1), 0.2)
        export_plots({{"a": r, "b": r}}, {str(tmp_path)!r})
        save_figure(paper_figures.plot_compensator_magnitude(), {str(tmp_path / "g.png")!r})
        print(before, matplotlib.get_backend())
    """)
    env = {**os.environ, "MPLBACKEND": "svg"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["svg", "svg"]
    assert (tmp_path / "controllers_compared.png").is_file() and (tmp_path / "g.png").is_file()
