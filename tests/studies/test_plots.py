"""A sweep's figures (drake_coop.studies.sweep.plots) from a hand-made runs table: axes named by
a human name and a unit, the verdict's bound drawn, only the status marks that occur listed, no
offset on any axis; a key the table of labels does not know still gets a label.
"""

import numpy as np
import pandas
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.ticker import ScalarFormatter

from drake_coop.io import style
from drake_coop.results import contact_force_tolerance
from drake_coop.studies.sweep.labels import key_label, metric_label
from drake_coop.studies.sweep.plots import sweep_figure

STIFFNESS = [3000, 10000, 30000]
AXES = [{"key": "plant.environment.stiffness", "values": STIFFNESS},
        {"key": "controller", "values": ["HeckCascade", "HybridForcePosition"]}]


def _frame(force=lambda k: 5.0 * k / 1e4) -> pandas.DataFrame:
    rows = []
    for controller in ("HeckCascade", "HybridForcePosition"):
        for stiffness in STIFFNESS:
            value = force(stiffness)
            rows.append({"run_id": f"{controller}{stiffness}", "controller": controller,
                         "plant.environment.stiffness": stiffness,
                         "status": "met" if abs(value - 5.0) < 0.1 else "missed",
                         "contact.contact_force_N": value,
                         "contact.contact_force_commanded_N": 5.0,
                         "free.object_position_error_m": 2e-6 * stiffness / 1e4,
                         "controller.rate": 1000})
    return pandas.DataFrame(rows)


def _legend_texts(ax) -> list[str]:
    return [text.get_text() for text in ax.get_legend().get_texts()]


def test_axes_carry_names_and_units():
    figure = sweep_figure(_frame(), AXES, "contact.contact_force_N")
    [ax] = figure.axes
    assert ax.get_xlabel() == "surface stiffness k_e [N/m]"
    assert ax.get_ylabel() == "contact force, largest, contact phase [N]"
    assert key_label("controller.rate") == "controller rate [Hz]"
    assert key_label("controller.motion.kp[2]") == "controller.motion.kp[2]"  # unknown: itself
    assert key_label("faults.sensors.some_force_N") == "faults.sensors.some_force_N [N]"
    assert metric_label("free.object_position_error_m").endswith("free motion [m]")


def test_the_commanded_value_and_its_band_are_drawn_and_only_marks_that_occur_listed():
    figure = sweep_figure(_frame(), AXES, "contact.contact_force_N")
    [ax] = figure.axes
    [band] = [c for c in ax.collections if c.get_gid() == style.BAND_GID]
    heights = band.get_paths()[0].vertices[:, 1]
    tolerance = contact_force_tolerance(5.0)
    assert np.isclose(heights.min(), 5.0 - tolerance) and np.isclose(heights.max(),
                                                                     5.0 + tolerance)
    texts = _legend_texts(ax)
    assert "commanded" in texts and "met" in texts and "missed" in texts
    assert not any(text.startswith(("failed", "refused")) for text in texts)


def test_an_error_gets_its_bound_and_no_axis_an_offset():
    # values like 4.9990–4.9995 N are where matplotlib would write "+4.999" beside the axis
    frame = _frame(force=lambda k: 4.999 + 1e-4 * np.log10(k))
    for metric in ("contact.contact_force_N", "free.object_position_error_m"):
        figure = sweep_figure(frame, AXES, metric)
        FigureCanvasAgg(figure).draw()
        [ax] = figure.axes
        for each in (ax, *ax.child_axes):
            for axis in (each.xaxis, each.yaxis):
                formatter = axis.get_major_formatter()
                if isinstance(formatter, ScalarFormatter):
                    assert not formatter.get_useOffset()
                assert axis.get_offset_text().get_text() == ""
    bounds = [line for line in ax.lines if line.get_gid() == style.BOUND_GID]
    assert bounds and np.allclose(bounds[0].get_ydata(), 1e-3)


def test_a_heatmap_names_both_axes_and_marks_the_bound():
    frame = _frame()
    frame["internal_force_error_N"] = np.linspace(0.01, 0.09, len(frame))
    axes = [AXES[1], AXES[0]]
    figure = sweep_figure(frame, axes, "contact.contact_force_N", layout="heatmap")
    ax = figure.axes[0]
    assert ax.get_ylabel() == "surface stiffness k_e [N/m]"
    outlined = [patch for patch in ax.patches if patch.get_gid() == style.BOUND_GID]
    assert len(outlined) == 4  # the four runs off 5 N by more than 0.1 N


@pytest.mark.parametrize("figure_format", ["pdf", "svg"])
def test_a_format_is_saved_with_its_header(figure_format, tmp_path):
    figure = sweep_figure(_frame(), AXES, "contact.contact_force_N")
    path = tmp_path / style.file_name("sweep", figure_format)
    style.save_figure(figure, path, figure_format)
    assert path.read_bytes().startswith(b"%PDF-" if figure_format == "pdf" else b"<?xml")


@pytest.mark.parametrize("command", [["run", "--out", "x"], ["compare", "--out", "x"],
                                     ["sweep", "--plot", "x"]])
def test_the_commands_that_draw_take_a_figure_format(command, capsys):
    from drake_coop.cli import main

    with pytest.raises(SystemExit) as exit_status:
        main([*command, "--figure-format", "jpg"])
    assert exit_status.value.code == 2
    assert "png" in capsys.readouterr().err


def test_a_group_without_the_metric_is_named_not_drawn():
    """A task of segments has no contact phase: in a sweep over tasks its group has no value of
    a phase's metric, and is listed as such instead of drawn as an empty line."""
    frame = _frame()
    frame.loc[frame["controller"] == "HybridForcePosition", "contact.contact_force_N"] = np.nan
    figure = sweep_figure(frame, AXES, "contact.contact_force_N")
    [ax] = figure.axes
    texts = _legend_texts(ax)
    assert "no value:\nHybridForcePosition" in texts
    assert "HybridForcePosition" not in texts and "HeckCascade" in texts
