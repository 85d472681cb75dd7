"""Plot functions (issue 11): they draw into the axes they are given, return the figure,
save only through save_figure, and never switch matplotlib's backend. Paper-grade figures
(issue 13): units per joint kind, every controller overlaid in its own colour and line
style, legends off the data, a grid for many joints, explained reversal markers, friction
against velocity, sweeps, PNG plus SVG/PDF written atomically."""

import os
import subprocess
import sys
import textwrap

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from tdcac_arm.errors import ConfigError
from tdcac_arm.scenario import load_scenario
from tdcac_arm.viz import paper_figures
from tdcac_arm.viz.comparison import plot_comparison
from tdcac_arm.viz.plots import (REVERSAL_LABEL, line_style, plot_command_torque,
                                 plot_friction, plot_friction_velocity, plot_result,
                                 plot_tracking_error, save_figure)
from tdcac_arm.viz.sweeps import plot_sweep


def _runs(scenario, duration, names=None, **overrides):
    sc = load_scenario(scenario, {"duration": duration, **overrides})
    return {n: sc.run(n) for n in (names or sc.controller_names)}, sc.robot


@pytest.fixture(scope="module")
def lm_runs():
    """Linear motor (prismatic, voltage drive), TDC and TDCAC; 1.2 s holds one reversal."""
    return _runs("paper_linear_motor", 1.2)


@pytest.fixture(scope="module")
def ur5_runs():
    """UR5 (revolute, torque drive), every controller of the scenario, 0.2 s."""
    return _runs("ur5_reversals", 0.2, settle=0.1)


def _visible(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _labels(fig):
    return [t for ax in _visible(fig) for t in (ax.get_xlabel(), ax.get_ylabel())]


def _legend_texts(fig):
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    return [t.get_text() for leg in legends for t in leg.get_texts()]


def test_plots_draw_into_the_given_axes(lm_runs):
    runs, _ = lm_runs
    backend = matplotlib.get_backend()
    fig = Figure()
    ax = fig.subplots()
    assert plot_tracking_error(runs["tdc"], axes=[ax], reversals=False) is fig
    assert len(ax.lines) == 1 and ax.get_xlabel() == "$t$ (s)" and ax.get_title() == "slider"
    assert plot_friction(runs["tdc"], axes=ax) is fig and len(ax.lines) == 2
    assert not fig.legends and ax.get_legend() is not None  # the caller's axes: legend inside

    fig2 = Figure()
    bars, traces = fig2.subplots(2, 1)
    assert plot_comparison(runs, axes=(bars, traces)) is fig2
    assert len(bars.patches) == 2 and len(traces.lines) == 2

    fig3 = Figure()
    ax3 = fig3.subplots()
    assert paper_figures.plot_compensator_magnitude((10.0, 100.0), ax=ax3) is fig3
    assert len(ax3.lines) == 2
    assert matplotlib.get_backend() == backend


def test_plots_without_axes_make_their_own_figure(lm_runs, tmp_path):
    figs = plot_result(lm_runs[0]["tdcac"])
    assert list(figs) == ["tracking_error", "command_torque", "friction", "friction_velocity"]
    assert all(isinstance(f, Figure) for f in figs.values())
    assert not list(tmp_path.iterdir())  # plotting writes nothing
    path = save_figure(figs["tracking_error"], tmp_path / "e.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["e.png"]  # atomic: no temp file left


def test_units_of_a_prismatic_voltage_driven_robot(lm_runs):
    runs, robot = lm_runs
    figs = plot_result(runs)
    assert all("(mm)" in y for y in (a.get_ylabel() for a in _visible(figs["tracking_error"])))
    assert [a.get_ylabel() for a in figs["command_torque"].axes] == ["$u$ (V)", "$\\tau$ (N)"]
    assert figs["friction"].axes[0].get_ylabel() == "$\\tau_f$ (N)"
    fv = figs["friction_velocity"].axes[0]
    assert fv.get_xlabel() == "$\\dot q$ (m/s)" and fv.get_ylabel() == "$\\tau_f$ (N)"
    assert "(mm)" in plot_comparison(runs).axes[0].get_ylabel()
    text = " ".join(_labels(figs["tracking_error"]) + _labels(figs["command_torque"]))
    assert "mrad" not in text and "N·m" not in text


def test_units_of_a_revolute_torque_driven_robot(ur5_runs):
    runs, robot = ur5_runs
    figs = plot_result(runs)
    for fig, unit in ((figs["tracking_error"], "(mrad)"), (figs["command_torque"], "(N·m)"),
                      (figs["friction"], "(N·m)"), (figs["friction_velocity"], "(N·m)")):
        ylabels = [a.get_ylabel() for a in _visible(fig)]
        assert len(ylabels) == robot.n and all(unit in y for y in ylabels), ylabels
    assert figs["command_torque"].axes[0].get_ylabel() == "$u = \\tau$ (N·m)"  # u is the torque
    assert "(rad/s)" in figs["friction_velocity"].axes[0].get_xlabel()
    assert " mm" not in " ".join(_labels(figs["tracking_error"]))


def test_every_controller_is_in_the_legend_in_its_own_colour_and_style(ur5_runs):
    runs, _ = ur5_runs
    assert len(runs) == 6 and runs["computed_torque"].diverged
    styles = [(line_style(k)["color"], str(line_style(k)["ls"])) for k in range(8)]
    assert len(set(s[0] for s in styles)) == 8 and len(set(s[1] for s in styles)) == 8
    for fig in (plot_tracking_error(runs), plot_command_torque(runs), plot_friction(runs),
                plot_friction_velocity(runs), plot_comparison(runs)):
        texts = _legend_texts(fig)
        assert all(n in texts for n in runs if not runs[n].diverged)
        assert "computed_torque (diverged)" in texts  # diverged at 0.149 s: said so
    ax = plot_tracking_error(runs).axes[0]
    a, b = ax.lines[0], ax.lines[1]  # tdc, tdcac
    assert a.get_label() == "tdc" and b.get_label() == "tdcac"
    assert a.get_color() != b.get_color() and a.get_linestyle() != b.get_linestyle()
    assert [ln.get_color() for ln in ax.lines[:6]] == [line_style(k)["color"] for k in range(6)]


def test_the_legend_covers_no_data(ur5_runs):
    fig = plot_tracking_error(ur5_runs[0])
    fig.draw_without_rendering()
    (legend,) = fig.legends
    box = legend.get_window_extent()
    assert not any(box.overlaps(ax.get_window_extent()) for ax in _visible(fig))
    assert box.y1 < min(ax.get_window_extent().y0 for ax in _visible(fig))  # below the grid


def test_seven_joints_make_a_grid_of_at_most_three_columns():
    runs, robot = _runs("panda_reversals", 0.2, ["tdc", "tdcac"], settle=0.1)
    assert robot.n == 7
    for fig in plot_result(runs).values():
        vis = _visible(fig)
        assert len(vis) == 7 and all(ax.get_ylabel() and ax.get_title() for ax in vis)
        assert vis[0].get_subplotspec().get_gridspec().ncols == 3
        hidden = [ax for ax in fig.axes if not ax.get_visible()]
        assert len(hidden) == 2 and not any(ax.lines for ax in hidden)
        w, h = fig.get_size_inches() * 150  # pixels at save_figure's dpi
        assert w <= 1400 and h <= 1400
        lowest = {ax.get_subplotspec().colspan.start: ax for ax in vis}  # last one per column
        assert all(ax.get_xlabel() for ax in lowest.values())


def test_reversal_markers_are_explained(lm_runs):
    runs, _ = lm_runs
    assert len(runs["tdc"].reversal_times()[0]) == 1
    assert REVERSAL_LABEL in _legend_texts(plot_tracking_error(runs))
    assert REVERSAL_LABEL not in _legend_texts(plot_tracking_error(runs, reversals=False))
    fig = paper_figures.plot_tracking_errors([("TDC", runs["tdc"]),
                                              ("TDCAC, $\\gamma$ = 1333 rad/s", runs["tdcac"])], 2.7)
    assert REVERSAL_LABEL in _legend_texts(fig)
    assert fig.axes[0].get_ylabel() == "$e = q_d - q$ (mm)" and "$F_c$ = 2.700 N" in fig.axes[0].get_title()


def test_friction_against_velocity_follows_the_model(lm_runs):
    runs, robot = lm_runs
    ax = plot_friction_velocity(runs).axes[0]
    model = [ln for ln in ax.lines if ln.get_label().startswith("friction model")]
    assert len(model) == 1 and len(ax.lines) == 3  # two controllers' samples and the curve
    v, f = model[0].get_data()
    fc = robot.friction.coulomb[0]
    assert f[v > 0] == pytest.approx(fc + robot.friction.viscous[0] * v[v > 0])
    assert f[v == 0].min() == pytest.approx(-robot.friction.static[0])  # the stick range
    assert f[v == 0].max() == pytest.approx(robot.friction.static[0])
    samples = ax.lines[0]
    qd, tf = samples.get_data()
    sliding = np.abs(qd) > 1e-3
    assert np.median(np.abs(np.abs(tf[sliding]) - fc)) < 0.05 * fc  # on the curve
    curve_only = plot_friction_velocity(robot)  # a Robot: the model alone
    assert [ln.get_label() for ln in curve_only.axes[0].lines] == [model[0].get_label()]
    assert not plot_friction_velocity(runs, model=None).axes[0].lines[2:]


def _sweep(values, diverged=(), failed=()):
    rows = [{"params": {"controllers.tdcac.gamma": v}, "max_abs_error": [1e-3 / (1 + i), 2e-3],
             "rms_error": [1e-4, 2e-4], "diverged": v in diverged} for i, v in enumerate(values)]
    rows += [{"params": {"controllers.tdcac.gamma": v}, "error": "boom", "diverged": None}
             for v in failed]
    return {"scenario": "ur5_reversals", "controller": "tdcac", "joints": ["a", "b"],
            "params": ["controllers.tdcac.gamma"], "runs": rows}


def test_sweep_plot_axes():
    fig = plot_sweep(_sweep([10, 100, 1000]), kinds=["revolute", "revolute"])
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and ax.get_xlabel().startswith("$\\gamma$ (rad/s)")
    assert ax.get_ylabel() == "max $|e|$, worst joint (mrad)"
    assert list(ax.lines[0].get_ydata()) == pytest.approx([2.0, 2.0, 2.0])  # worst = joint b
    ax = plot_sweep(_sweep([1, 2, 3]), "rms_error", joint="a").axes[0]
    assert ax.get_xscale() == "linear" and ax.get_ylabel() == "RMS $e$, a (mrad or mm)"
    assert list(ax.lines[0].get_ydata()) == pytest.approx([0.1, 0.1, 0.1])
    assert len(plot_sweep(_sweep([1, 2, 3]), joint="all").axes[0].lines) == 2
    assert plot_sweep(_sweep([-1, 10, 100])).axes[0].get_xscale() == "linear"  # not all positive
    ax = plot_sweep(_sweep(["nominal", "true"])).axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["nominal", "true"]
    with pytest.raises(ConfigError):
        plot_sweep(_sweep([1, 2]), "no_such_metric")
    with pytest.raises(ConfigError):
        plot_sweep(_sweep([1, 2]), param="controllers.tdc.kd")


def test_sweep_plot_marks_diverged_and_failed_runs():
    ax = plot_sweep(_sweep([10, 30, 100, 300], diverged=(300,), failed=(1000,))).axes[0]
    assert {"diverged run", "failed run (error)"} <= set(_legend_texts(ax.figure))
    assert list(ax.lines[0].get_xdata()) == [10, 30, 100]  # diverged run off the curve
    marks = {ln.get_label(): list(ln.get_xdata()) for ln in ax.lines[1:]}
    assert marks == {"diverged run": [300.0], "failed run (error)": [1000.0]}


def test_save_figure_writes_every_format_atomically(lm_runs, tmp_path):
    fig = plot_tracking_error(lm_runs[0])
    path = save_figure(fig, tmp_path / "e.png", formats=("png", "svg"))
    assert path == tmp_path / "e.png" and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    svg = (tmp_path / "e.svg").read_text()
    assert svg.startswith("<?xml") and "<svg" in svg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.png", "e.svg"]
    save_figure(fig, tmp_path / "f", formats=("pdf",))
    assert (tmp_path / "f.pdf").read_bytes()[:5] == b"%PDF-"

    bad = tmp_path / "bad"
    bad.mkdir()
    with pytest.raises(ConfigError, match="figure format"):
        save_figure(fig, bad / "e.png", formats=("png", "nope"))
    broken = Figure()
    broken.text(0.5, 0.5, "$\\frac{1$")  # mathtext that cannot render
    (bad / "keep.png").write_bytes(b"old")
    with pytest.raises(ValueError):
        save_figure(broken, bad / "keep.png", formats=("png", "svg"))
    assert [p.name for p in bad.iterdir()] == ["keep.png"]  # no partial or temp file
    assert (bad / "keep.png").read_bytes() == b"old"  # the old file is intact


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


def test_tool_path_figure_shows_desired_and_magnified_actual_paths():
    """ur5_circle: the desired path is forward kinematics of q_ref (on the 0.1 m circle about
    the home position), the actual one p_d + k (p - p_d) with k in the legend; the comparison
    figure adds both panels."""
    from tdcac_arm.task_space import tool_poses
    from tdcac_arm.viz.tool_path import plot_tool_path, tool_paths

    runs, robot = _runs("ur5_circle", 0.6)
    frame, paths = tool_paths(runs, robot)
    home = tool_poses(robot, "tool0", robot.home[None])[0][0]
    t, d, a = paths["tdc"]
    np.testing.assert_allclose(np.linalg.norm(d - home, axis=1), 0.1, atol=1e-6)
    fig = plot_tool_path(runs, robot)
    ax = fig.axes[0]
    labels = [line.get_label() for line in ax.get_lines()]
    worst = max(np.linalg.norm(a - d, axis=1).max() for _, d, a in paths.values())
    extent = 0.2 * 1e3  # mm: the path's span in its plane (~ one diameter)
    k = 10 ** np.floor(np.log10(0.1 * np.ptp(ax.get_lines()[0].get_xdata()) / 1e3 / worst))
    assert labels[0] == "desired" and labels[1] == f"tdc (error x{k:g})" and k >= 10
    desired, shown = ax.get_lines()[0], ax.get_lines()[1]
    # shown - desired = k (p - p_d) in the plane: its length is at most k |p - p_d|
    gap = np.hypot(shown.get_xdata() - desired.get_xdata(), shown.get_ydata() - desired.get_ydata())
    np.testing.assert_array_less(gap, k * np.linalg.norm(a - d, axis=1) * 1e3 + 1e-9)
    assert gap.max() > 0.2 * k * np.linalg.norm(a - d, axis=1).max() * 1e3  # part is normal
    assert np.ptp(desired.get_xdata()) <= extent + 1e-6
    big = plot_comparison(runs, 0.1, robot=robot)
    assert len(big.axes) == 4 and "tool0" in big.axes[3].get_ylabel()
