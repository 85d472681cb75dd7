"""Notebooks: examples/notebook.ipynb executed in a real kernel (its outputs inspected: the
result tables, an inline PNG figure, the animation iframe), and tdcac_arm.notebook's helpers
(iframe escaping, pass-through to export_animation_html, IPython optional, figure display)."""

import base64
import html
import sys
from types import SimpleNamespace
from html.parser import HTMLParser
from pathlib import Path

import pytest

import tdcac_arm.notebook as nbmod

EX = Path(__file__).parent.parent / "examples"


class _Iframes(HTMLParser):
    """Every <iframe>'s attributes, decoded the way a browser decodes them."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.frames: list[dict] = []
        self.tags: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag == "iframe":
            self.frames.append(dict(attrs))


def iframes(markup: str) -> _Iframes:
    p = _Iframes()
    p.feed(markup)
    p.close()
    return p


# ------------------------------------------------------------------ the example notebook
@pytest.fixture(scope="module")
def executed():
    """examples/notebook.ipynb run top to bottom in a fresh ipykernel (about 10 s)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(EX / "notebook.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(EX)}})
    client.execute()
    return nb


def tagged(nb, tag):
    cells = [c for c in nb.cells if tag in c.get("metadata", {}).get("tags", [])]
    assert cells, f"no cell tagged {tag!r}"
    return cells


def data(cell, mime):
    out = [o["data"][mime] for o in cell.outputs if mime in o.get("data", {})]
    assert len(out) == 1, (mime, [list(o.get("data", {})) for o in cell.outputs])
    return out[0]


def test_notebook_runs_without_errors(executed):
    for cell in executed.cells:
        if cell.cell_type == "code":
            assert not [o for o in cell.outputs if o["output_type"] == "error"]
            assert not [o for o in cell.outputs if o.get("name") == "stderr"], cell.source


def test_notebook_result_cells_show_tables(executed):
    cells = tagged(executed, "result")
    assert len(cells) == 2
    for cell, ctl in zip(cells, ("tdc", "tdcac")):
        page = data(cell, "text/html")
        assert "<table" in page and "<th>max |e|</th>" in page and "<th>RMS e</th>" in page
        assert f"controller <b>{ctl}</b>" in page and "robot <b>linear_motor</b>" in page
        assert "duration <b>2 s</b>" in page
        assert "<td>slider</td><td>prismatic</td>" in page
        assert page.count(" mm</td>") == 2 and "mrad" not in page
    metrics = data(tagged(executed, "metrics")[0], "text/html")
    assert "<table" in metrics and "<td>slider</td>" in metrics and "after t = 0.5 s" in metrics


def test_notebook_plot_is_an_inline_png(executed):
    cell = tagged(executed, "plot")[0]
    png = base64.b64decode(data(cell, "image/png"))
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_notebook_animation_is_an_iframe(executed):
    page = data(tagged(executed, "animation")[0], "text/html")
    p = iframes(page)
    assert p.tags == ["div", "iframe"] and len(p.frames) == 1
    doc = p.frames[0]["srcdoc"]
    assert "MeshCat" in doc and "tdcac_ready" in doc and doc.rstrip().endswith("</html>")
    assert "height: 400px" in p.frames[0]["style"]


def test_notebook_is_stored_without_outputs():
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(EX / "notebook.ipynb", as_version=4)
    nbformat.validate(nb)
    assert all(not c.get("outputs") and c.get("execution_count") is None
               for c in nb.cells if c.cell_type == "code")


def test_figures_display_inline_in_a_bare_kernel():
    """What a user gets: a figure built outside pyplot shows as text/plain in a fresh kernel
    until tdcac_arm.notebook is imported, then as PNG; pyplot is never imported."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    v4 = nbformat.v4
    make = ("from matplotlib.figure import Figure\n"
            "fig = Figure(figsize=(2, 2)); fig.add_subplot().plot([0, 1])\nfig")
    nb = v4.new_notebook(cells=[
        v4.new_code_cell(make),
        v4.new_code_cell("import tdcac_arm.notebook\n" + make),
        v4.new_code_cell("import sys\n'matplotlib.pyplot' in sys.modules")])
    nbclient.NotebookClient(nb, timeout=60, kernel_name="python3").execute()
    before, after, pyplot = ([o for o in c.outputs if o["output_type"] == "execute_result"][0]
                             for c in nb.cells)
    assert "image/png" not in before["data"]  # the gap this module fills
    assert base64.b64decode(after["data"]["image/png"])[:4] == b"\x89PNG"
    assert pyplot["data"]["text/plain"] == "False"


# ------------------------------------------------------------------ tdcac_arm.notebook
def test_iframe_escapes_the_page():
    page = ('<!DOCTYPE html><html><head><title>a "b" & \'c\'</title></head><body>'
            '<script>var s = "</iframe><script>alert(1)</script>"; x = 1 < 2 && 3 > 2;</script>'
            '</body></html>')
    markup = nbmod.animation_iframe(page, height=300)
    p = iframes(markup)
    assert p.tags == ["iframe"] and p.frames[0]["srcdoc"] == page
    assert p.frames[0]["style"] == "width: 100%; height: 300px; border: 1px solid #ccc;"
    inner = markup[len('<iframe srcdoc="'):markup.index('" style=')]
    assert not set(inner) & set("<>\"'") and html.unescape(inner) == page
    assert 'height: 30em' in nbmod.animation_iframe("x", height="30em")


def test_show_animation_passes_arguments_through(monkeypatch, tmp_path):
    pytest.importorskip("IPython")
    import tdcac_arm.viz.animation as anim

    seen = {}

    def fake_export(robot, results, path, **kw):
        seen.update(robot=robot, results=results, kw=kw, path=Path(path))
        Path(path).write_text("<html><body>page & \"quotes\"</body></html>", encoding="utf-8")
        return Path(path)

    monkeypatch.setattr(anim, "export_animation_html", fake_export)
    runs = {"tdc": object(), "tdcac": object()}  # a mapping goes through as it is
    out = nbmod.show_animation("robot", runs, fps=12, max_frames=40, height=250)
    assert seen["robot"] == "robot" and seen["results"] is runs
    assert seen["kw"] == {"fps": 12, "max_frames": 40}
    assert not seen["path"].exists()  # the temporary file is gone
    frame = iframes(out.data).frames[0]
    assert frame["srcdoc"] == "<html><body>page & \"quotes\"</body></html>"
    assert out._repr_html_() == out.data


def test_show_animation_real_page(motor):
    pytest.importorskip("IPython")
    from tdcac_arm.controllers import TDCAC
    from tdcac_arm.simulation import simulate
    from tdcac_arm.trajectory import load_trajectory

    r = simulate(motor, TDCAC(1, mbar=0.3, gamma=1333.0),
                 load_trajectory("paper_decaying_sine", 1), duration=0.2, period=1e-3)
    doc = iframes(nbmod.show_animation(motor, r, max_frames=10).data).frames[0]["srcdoc"]
    assert "MeshCat" in doc and "tdcac_ready" in doc


def test_show_animation_needs_ipython(monkeypatch):
    monkeypatch.setitem(sys.modules, "IPython", None)  # import IPython -> ImportError
    with pytest.raises(ImportError, match="needs IPython .*pip install ipykernel"):
        nbmod.show_animation(None, None)
    assert nbmod.enable_inline_figures() is False


def test_enable_inline_figures_registers_once():
    pytest.importorskip("IPython")
    from IPython.core.formatters import DisplayFormatter
    from matplotlib.figure import Figure

    shell = SimpleNamespace(display_formatter=DisplayFormatter())
    png = shell.display_formatter.formatters["image/png"]
    with pytest.raises(KeyError):
        png.lookup_by_type(Figure)
    assert nbmod.enable_inline_figures(shell) is True
    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1])
    data, _ = shell.display_formatter.format(fig)
    assert base64.b64decode(data["image/png"])[:4] == b"\x89PNG"
    # a user's choice stays: an SVG formatter registered first is kept, PNG not added
    other = SimpleNamespace(display_formatter=DisplayFormatter())
    svg = other.display_formatter.formatters["image/svg+xml"]
    svg.for_type(Figure, lambda f: "<svg/>")
    assert nbmod.enable_inline_figures(other) is True
    assert "image/png" not in other.display_formatter.format(fig)[0]
    assert nbmod.enable_inline_figures(object()) is False  # not a shell
