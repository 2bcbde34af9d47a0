"""The figures of a run and of a comparison, for every registered controller, from short real
runs of the real plant (the paper's task five times faster, 0.2 s; one run per controller, shared
by the module): each renders, in every format, with the touchdown, the judged windows and each
verdict's bound drawn at the verdict's threshold, no axis with an offset, every curve of the
arms drawn or checked equal.
"""

import numpy as np
import pytest
from matplotlib.ticker import ScalarFormatter
from scenarios import quick

from drake_coop.config.controllers import controller_names, default_config
from drake_coop.config.scenario import SUMMARY_WINDOW, Scenario
from drake_coop.io import figures, style
from drake_coop.io.comparison_figure import comparison
from drake_coop.results import ACCEPTANCE, contact_force_tolerance, internal_tolerances
from drake_coop.run import run_scenario

CONTROLLERS = controller_names()
#: What each format's file starts with.
HEADERS = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


def quick_scenario(name: str) -> Scenario:
    """The paper's task under controller ``name``, five times faster and 0.2 s long."""
    return quick(Scenario(controller=default_config(name)))


@pytest.fixture(scope="module")
def results():
    return {name: run_scenario(quick_scenario(name), analyze_final_hold=False,
                               check_path=False, monitor=name == "HeckCascade")
            for name in CONTROLLERS}


def _artists(ax, gid: str) -> list:
    return [artist for artist in (*ax.lines, *ax.collections, *ax.patches)
            if artist.get_gid() == gid]


def _drawn(figure) -> None:
    """Render the figure (as a file would be), so that every tick and text exists."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure).draw()


def _no_offsets(figure) -> None:
    for ax in [ax for parent in figure.axes for ax in (parent, *parent.child_axes)]:
        for axis in (ax.xaxis, ax.yaxis):
            formatter = axis.get_major_formatter()
            if isinstance(formatter, ScalarFormatter):
                assert not formatter.get_useOffset(), ax.get_ylabel()
            assert axis.get_offset_text().get_text() == "", ax.get_ylabel()


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_run_figure_renders_for_every_controller(results, name, tmp_path):
    result = results[name]
    makers = [(figures.FIGURE_3, figures.figure_3), (figures.FIGURE_4, figures.figure_4)]
    if name == "HeckCascade":
        makers.append((figures.LYAPUNOV, figures.figure_lyapunov))
    assert figures.has_lyapunov(result.logs) == (name == "HeckCascade")
    for stem, make in makers:
        figure = make(result)
        path = tmp_path / style.file_name(stem)
        style.save_figure(figure, path)
        assert path.read_bytes().startswith(HEADERS["png"])
        _no_offsets(figure)
        for ax in figure.axes:
            assert len(_artists(ax, style.TOUCHDOWN_GID)) == 1
            assert len(_artists(ax, style.WINDOW_GID)) == 2  # both phases reached
            legend = ax.get_legend()
            assert legend is not None
            box, frame = legend.get_window_extent(), ax.get_window_extent()
            assert box.x0 >= frame.x1  # beside the data, not on it


def test_a_run_folder_gets_its_figures_in_the_format_asked_and_lists_them(results, tmp_path):
    import json

    from drake_coop.io.folders import write_results

    out = write_results(results["HeckCascade"], tmp_path / "run", "svg")
    listed = json.loads((out / "manifest.json").read_text())["files"]
    for stem in (figures.FIGURE_3, figures.FIGURE_4, figures.LYAPUNOV):
        assert f"{stem}.svg" in listed and (out / f"{stem}.svg").is_file()
    assert not any(name.endswith(".png") for name in listed)


@pytest.mark.parametrize("samples", [0, 1, 60])
def test_a_run_that_ended_early_is_drawn(results, samples, tmp_path):
    """A failed run's logs end early (or hold nothing): its figures still render, with the
    judged windows it reached."""
    result = results["HeckCascade"]
    logs = {name: values[:samples] for name, values in result.logs.items()}
    short = type(result)(**{**result.__dict__, "logs": logs, "status": "failed"})
    paths = figures.save_figures(short, tmp_path)
    assert len(paths) == 3 and all(path.stat().st_size > 0 for path in paths)


def test_the_bounds_are_the_verdicts(results):
    result = results["HeckCascade"]
    scenario = result.scenario
    windows = [(0.1 - SUMMARY_WINDOW, 0.1), (0.2 - SUMMARY_WINDOW, 0.2)]
    fig3 = figures.figure_3(result)
    for ax, bound in ((fig3.axes[2], ACCEPTANCE.position_m),
                      (fig3.axes[3], ACCEPTANCE.orientation_rad)):
        [line] = _artists(ax, style.BOUND_GID)
        assert np.allclose(line.get_ydata(), bound)
        bands = _artists(ax, style.BAND_GID)
        assert len(bands) == 2
        for band, (start, end) in zip(bands, windows, strict=True):
            vertices = band.get_paths()[0].vertices
            assert np.isclose(vertices[:, 0].min(), start) and np.isclose(
                vertices[:, 0].max(), end)
            assert np.isclose(vertices[:, 1].max(), bound)
    summary = result.summary["contact"]
    forces, moments = internal_tolerances(summary["internal_force_commanded_per_arm_N"],
                                          summary["internal_moment_lever_m"])
    fig4 = figures.figure_4(result)
    for ax, bound in ((fig4.axes[3], max(forces)), (fig4.axes[4], max(moments))):
        [line] = _artists(ax, style.BOUND_GID)
        assert np.allclose(line.get_ydata(), bound)
    tolerance = contact_force_tolerance(summary["contact_force_commanded_N"])
    [band] = _artists(fig4.axes[1], style.BAND_GID)
    heights = band.get_paths()[0].vertices[:, 1]
    assert np.isclose(heights.max() - heights.min(), 2 * tolerance)
    assert np.isclose(0.5 * (heights.max() + heights.min()), summary["contact_force_commanded_N"])
    [line] = _artists(fig4.axes[2], style.BOUND_GID)
    assert np.allclose(line.get_ydata(), tolerance)
    assert scenario.task.motion_end == pytest.approx(0.1)


def test_arms_that_coincide_are_drawn_once_and_named_so(results):
    """The paper's arms are mirror images: their internal errors' norms are one curve (checked),
    labelled with both names; an arm made different is drawn as a curve of its own."""
    result = results["HeckCascade"]
    fig4 = figures.figure_4(result)
    labels = [line.get_label() for line in fig4.axes[3].lines if line.get_gid() is None
              and not line.get_label().startswith("_")]
    assert any("arm1 = arm2" in label for label in labels), labels
    changed = dict(result.logs)
    changed["internal_wrenches"] = result.logs["internal_wrenches"].copy()
    changed["internal_wrenches"][:, 7] += 1e-3  # arm 2's f_y
    other = figures.figure_4(type(result)(**{**result.__dict__, "logs": changed}))
    labels = [line.get_label() for line in other.axes[3].lines
              if not line.get_label().startswith("_")]
    assert any(label.startswith("‖Δf_I‖ arm1\n") for label in labels)
    assert any(label.startswith("‖Δf_I‖ arm2\n") for label in labels)
    assert np.array_equal(figures.peak_envelope(np.array([0.0, 3.0, 0.0, 1.0, 0.0]), 3),
                          [3.0, 3.0, 3.0, 1.0, 1.0])
    lyapunov = figures.figure_lyapunov(result)
    labels = [line.get_label() for line in lyapunov.axes[0].lines]
    assert "V₁ (11) arm1 = arm2" in labels and "V₃ (Prop. 2)" in labels
    assert "[J]" in lyapunov.axes[0].get_ylabel() and "[W]" in lyapunov.axes[1].get_ylabel()


def test_values_below_a_log_floor_are_marked_and_said_so():
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    t = np.linspace(0.0, 1.0, 101)
    assert style.plot_floored(ax, t, np.where(t < 0.5, 1e-12, 1e-3), 1e-9, color="k")
    [marks] = [line for line in ax.lines if line.get_gid() == style.FLOOR_GID]
    assert np.all(marks.get_ydata() == 1e-9)
    assert "drawn at the floor" in style.floor_handle(1e-9, "N").get_label()
    assert style.log_floor(np.array([8.4e-7, 1e-3]), 5e-8) == pytest.approx(1e-7)


@pytest.mark.parametrize("figure_format", ["pdf", "svg"])
def test_pdf_and_svg_are_written_and_valid(results, figure_format, tmp_path):
    paths = figures.save_figures(results["HeckCascade"], tmp_path, figure_format)
    assert [path.name for path in paths] == [
        f"{stem}.{figure_format}" for stem in (figures.FIGURE_3, figures.FIGURE_4,
                                               figures.LYAPUNOV)]
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(HEADERS[figure_format]), path
        assert (b"%%EOF" in data[-32:]) if figure_format == "pdf" else data.rstrip().endswith(
            b"</svg>")


def test_the_comparison_draws_every_controller_without_a_silent_floor(results, tmp_path):
    runs = {name: result.logs for name, result in results.items()}
    figure = comparison(quick_scenario("HeckCascade"), runs)
    _drawn(figure)
    _no_offsets(figure)
    from matplotlib.legend import Legend

    [controllers] = [child for child in figure.axes[0].get_children()
                     if isinstance(child, Legend) and child is not figure.axes[0].get_legend()]
    assert [text.get_text() for text in controllers.get_texts()] == CONTROLLERS
    cascade = results["HeckCascade"].summary["contact"]["internal_force_error_N"]
    assert figure.axes[2].get_ylim()[0] < max(cascade)  # the cascade's steady state shows
    for ax in figure.axes[:3]:
        [line] = _artists(ax, style.BOUND_GID)
        below = [artist for artist in ax.lines if artist.get_gid() == style.FLOOR_GID]
        texts = [text.get_text() for text in ax.get_legend().get_texts()]
        assert not below or any("drawn at the floor" in text for text in texts)
    style.save_figure(figure, tmp_path / "comparison.svg", "svg")
    assert (tmp_path / "comparison.svg").read_bytes().startswith(HEADERS["svg"])


def test_a_format_not_offered_is_refused():
    from drake_coop.errors import ConfigError

    with pytest.raises(ConfigError, match="png, pdf, svg"):
        style.file_name("fig", "jpg")


def test_windows_of_different_bounds_each_get_their_own():
    """Commands of different sizes (a force profile's 2, 8 and 4 N) are judged against bounds
    of their own: each is drawn over its own window only, labelled once."""
    from matplotlib.figure import Figure

    ax = Figure().subplots()
    windows, bounds = [(0.45, 0.5), (0.95, 1.0), (1.45, 1.5)], [0.05, 0.16, 0.08]
    style.acceptance_bound(ax, bounds, windows, floor=1e-5, text="bounds")
    lines = _artists(ax, style.BOUND_GID)
    bands = _artists(ax, style.BAND_GID)
    assert len(lines) == len(bands) == 3
    for line, band, (start, end), bound in zip(lines, bands, windows, bounds, strict=True):
        [segment] = line.get_segments()
        assert np.allclose(segment, [[start, bound], [end, bound]])
        vertices = band.get_paths()[0].vertices
        assert np.isclose(vertices[:, 1].max(), bound) and np.isclose(vertices[:, 0].max(), end)
    assert [line.get_label() for line in lines][0] == "bounds"
