"""Every notebook runs, top to bottom, in a fresh kernel (short horizon), and shows its figures.

A notebook fails if a cell raises, or if a figure it makes is not shown as an image. IPython draws
a ``matplotlib.figure.Figure`` as PNG only once the inline backend's formatters are registered
(``%matplotlib inline`` in the first code cell; importing pyplot under the inline backend does it
too, an object-API Figure alone does not): before that, a cell ending with a Figure shows
``<Figure size 700x900 with 4 Axes>`` as text, and the notebook still "runs". So the kernel counts
the Figures each cell makes, and every cell must show at least as many ``image/png`` outputs.

The kernel gets ipykernel's own matplotlib backend, as in Jupyter: MPLBACKEND is removed from its
environment (``MPLBACKEND=Agg`` would turn ``plt.show()`` into a no-op and hide every pyplot
figure).
"""

import json
import os
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))

#: Run before a notebook's first cell: count the Figures each cell makes, by the cell's execution
#: count (IPython's post_run_cell gets the count the cell reports). It registers no display
#: formatter: a notebook that does not ask for images gets none.
_COUNT_FIGURES = """\
import collections as _collections
import matplotlib.figure as _matplotlib_figure
_figures_made, _figures_pending = _collections.Counter(), [0]
_figure_init = _matplotlib_figure.Figure.__init__
def _counting_figure_init(self, *args, **kwargs):
    _figure_init(self, *args, **kwargs)
    _figures_pending[0] += 1
def _count_figures_of_cell(result):
    if _figures_pending[0]:
        _figures_made[result.execution_count] += _figures_pending[0]
    _figures_pending[0] = 0
_matplotlib_figure.Figure.__init__ = _counting_figure_init
get_ipython().events.register("post_run_cell", _count_figures_of_cell)
"""
#: Run after a notebook's last cell: the counts, as JSON on stdout.
_REPORT_FIGURES = "import json as _json; print(_json.dumps(_figures_made))"

#: Executing one notebook (short horizon) must take less than this (s).
TIME_LIMIT = 60.0


def execute(book: nbformat.NotebookNode, path: Path) -> dict[int, int]:
    """Execute ``book`` in a fresh kernel in ``path``; the number of Figures made per execution
    count. The counting cells run around the notebook's and are removed again."""
    cells = book.cells
    book.cells = ([nbformat.v4.new_code_cell(_COUNT_FIGURES)] + cells
                  + [nbformat.v4.new_code_cell(_REPORT_FIGURES)])
    try:
        NotebookClient(book, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(path)}}).execute()
        report = book.cells[-1]
    finally:
        book.cells = cells
    text = "".join(output.get("text", "") for output in report.outputs
                   if output.get("output_type") == "stream")
    return {int(count): made for count, made in json.loads(text).items()}


def figure_problems(book: nbformat.NotebookNode, made: dict[int, int]) -> list[str]:
    """Where an executed ``book`` makes a figure it does not show as an image: each code cell must
    show an ``image/png`` for every Figure it makes, and no output may show a Figure as text."""
    problems = []
    for index, cell in enumerate(book.cells):
        if cell.cell_type != "code":
            continue
        outputs = cell.get("outputs", [])
        images = sum("image/png" in output.get("data", {}) for output in outputs)
        texts = [output.get("text", "") for output in outputs
                 if output.get("output_type") == "stream"]
        texts += [output["data"].get("text/plain", "") for output in outputs
                  if "data" in output and "image/png" not in output["data"]]
        first_line = cell.source.strip().splitlines()[0] if cell.source.strip() else ""
        where = f"cell {index} ({first_line[:40]!r})"
        if any("<Figure size" in text for text in texts):
            problems.append(f"{where}: shows a Figure as text, not as an image "
                            f"(is `%matplotlib inline` in the first code cell?)")
        count = made.get(cell.get("execution_count"), 0)
        if images < count:
            problems.append(f"{where}: makes {count} Figure(s) but shows {images} image(s)")
    return problems


@pytest.fixture
def kernel_environment(monkeypatch):
    """The short horizon, and ipykernel's own matplotlib backend (as in Jupyter)."""
    monkeypatch.setenv("DRAKE_COOP_NOTEBOOK_SHORT", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)


def test_there_are_the_four_notebooks():
    assert {path.stem for path in NOTEBOOKS} == {
        "paper_reproduction", "controller_stages", "build_your_own", "robots"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_runs_and_shows_its_figures(path, kernel_environment):
    book = nbformat.read(path, as_version=4)
    assert all(not cell.get("outputs") for cell in book.cells if cell.cell_type == "code"), \
        "notebooks are committed with their outputs stripped"
    start = time.perf_counter()
    made = execute(book, path.parent)
    elapsed = time.perf_counter() - start
    errors = [output for cell in book.cells if cell.cell_type == "code"
              for output in cell.get("outputs", []) if output.get("output_type") == "error"]
    assert not errors
    assert sum(made.values()) > 0, "every notebook draws figures"
    problems = figure_problems(book, made)
    assert not problems, "\n".join(problems)
    assert elapsed < TIME_LIMIT, f"{path.name} took {elapsed:.1f} s (short horizon)"
    assert os.environ.get("DRAKE_COOP_NOTEBOOK_SHORT") == "1"


def test_a_figure_shown_as_text_fails(kernel_environment, tmp_path):
    """The check itself: a Figure before ``%matplotlib inline`` is text, and is caught; the same
    cell after it is an image, and passes; so is a pyplot figure."""
    cell = ("from matplotlib.figure import Figure\n"
            "figure = Figure()\nfigure.subplots().plot([0, 1])\nfigure")
    book = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell(cell),
        nbformat.v4.new_code_cell("repr(figure)"),
        nbformat.v4.new_code_cell("%matplotlib inline"),
        nbformat.v4.new_code_cell(cell),
        nbformat.v4.new_code_cell(
            "import matplotlib.pyplot as plt\nplt.plot([0, 1])\nplt.show()"),
    ])
    problems = figure_problems(book, execute(book, tmp_path))
    assert [problem.split(" (")[0] for problem in problems] == ["cell 0", "cell 0", "cell 1"]
