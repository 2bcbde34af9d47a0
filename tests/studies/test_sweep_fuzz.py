"""Property: any edit of a good sweep file (a line deleted, duplicated or cut off, a value
retyped or tagged, a key renamed, a stray character) loads or is refused before anything runs
with a one-line ConfigError naming the file and the line, the field or the run; and any value
of ``drake-coop sweep``'s options is accepted, or refused in one line before the sweep file is
read and before anything is written.

The sweep is read by :func:`drake_coop.studies.sweep.load_sweep`, which resolves and validates
every run; a sweep is capped at a few runs here (``MAX_RUNS`` patched), so that a mutant drawing
thousands of runs is refused as one over the cap is, at once.
"""

import re
from unittest import mock

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drake_coop.config.tasks import task_names
from drake_coop.errors import ConfigError
from drake_coop.studies.sweep import spec
from drake_coop.studies.sweep.spec import load_sweep

SOURCE = "sweep.yaml"
#: Two runs (mode zip) over a list axis, a uniform random axis and a random choice of controller.
GOOD = """# a sweep
base: paper
set:
  simulation.duration: 0.6
  controller.rate: 1000
axes:
- key: task.squeeze_force
  values: [8, 12]
- key: plant.environment.stiffness
  random: {low: 5000, high: 20000, count: 2}
- key: controller
  random:
    choices: [HeckCascade, HybridForcePosition]
    count: 2
seed: 3
mode: zip
"""
_KEYS = ["base", "set", "axes", "seed", "mode", "key", "values", "random", "low", "high",
         "count", "choices", "task", "controller", "simulation.duration", "controller.rate",
         "task.squeeze_force", "plant.environment.stiffness", "controller.motion.kp[2]",
         "controller.motion.kp[9]", "plant.arms[0].name", "plant.nothing", "task.squeeze_force.x",
         "_anchor", "a..b", "[0]", "faults.sensors.noise_force_N", "plant"]
_SCALARS = st.one_of(
    st.text(max_size=12),
    st.floats().map(repr),
    st.integers(-10**20, 10**20).map(str),
    st.sampled_from(["nan", ".nan", "inf", "-.inf", "1e999", "1e4", "yes", "~", "", "[]", "{}",
                     "[1, x]", "{a: 1}", "[8, 12]", "[[1, 2], 3]", "'q", '"', "- 1", "*a",
                     "&a 1", "!!str 3", "!!python/name:os.system", "!Rpy {deg: [0, 0, 0]}",
                     "010", "1:30", "0b11", "1_000", "0x10", "0o7", "-0", "true", "null",
                     "paper", "three_arm", "force_profile", "wipe", "nowhere.yaml", "/",
                     "/dev/null", "scenarios/wipe.yaml", "grid", "zip", "cross", "HeckCascade",
                     "HybridForcePosition", "Nope", "0", "1", "2", "-1", "5000", "5001",
                     "4294967296", "{low: 1, high: 2, count: 3}", "{choices: [1], count: 1}",
                     "{plant: 3}", "{simulation: {duration: 0.1}}", "a" * 300, "? x", "|", ">",
                     "%", "@", "`", "=", "<<", "{key: task.squeeze_force, values: [1]}",
                     "1e308", "-1e308", "100000000000000000000", "4294967297"]),
)
#: The values of a random axis's options: any number, or the extremes.
_NUMBERS = st.one_of(st.floats(), st.integers(-10**20, 10**20),
                     st.sampled_from([1.7976931348623157e308, -1.7976931348623157e308, 5e-324,
                                      0, 1, 5000, 5001, 10**20]))
#: A value after "key: ", or an item of a flow list or mapping.
_VALUE = re.compile(r"(?<=: )[^\n{}\[\],]+|(?<=[\[ ])[^,\[\]{}\n ]+(?=[,\]])")
#: A key before ": ".
_KEY = re.compile(r"[A-Za-z_][\w.\[\]]*(?=:)")


@st.composite
def _mutated(draw) -> str:
    text = GOOD
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "duplicate", "scalar", "tag", "key", "truncate",
                                     "tab", "character", "indent", "uniform", "choices"]))
        lines = text.splitlines(keepends=True)
        at = draw(st.integers(0, len(text)))
        if kind in ("delete", "duplicate", "indent") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i:i + 1] = ([] if kind == "delete" else [lines[i], lines[i]]
                              if kind == "duplicate" else ["  " + lines[i]])
            text = "".join(lines)
        elif kind in ("scalar", "tag") and (spans := [m.span() for m in _VALUE.finditer(text)]):
            start, end = draw(st.sampled_from(spans))
            new = (draw(_SCALARS) if kind == "scalar"
                   else f"{draw(st.sampled_from(['!Foo', '!!str', '!!int', '!!map', '&a', '*a']))}"
                        f" {text[start:end]}")
            text = text[:start] + new + text[end:]
        elif kind == "key" and (spans := [m.span() for m in _KEY.finditer(text)]):
            start, end = draw(st.sampled_from(spans))
            text = text[:start] + draw(st.sampled_from(_KEYS)) + text[end:]
        elif kind == "uniform" and "{low: 5000, high: 20000, count: 2}" in text:
            low, high, count = draw(_NUMBERS), draw(_NUMBERS), draw(_NUMBERS)
            text = text.replace("{low: 5000, high: 20000, count: 2}",
                                f"{{low: {low!r}, high: {high!r}, count: {count!r}}}")
        elif kind == "choices" and "    count: 2\n" in text:
            text = text.replace("    count: 2\n", f"    count: {draw(_NUMBERS)!r}\n")
        elif kind == "truncate":
            text = text[:at]
        elif kind == "tab":
            text = text[:at] + "\t" + text[at:]
        elif kind == "character":
            text = text[:at] + draw(st.characters()) + text[at:]
    return text


#: What a refusal of the whole file names instead of a line.
_WHOLE_FILE = ("must hold exactly one YAML document", "nested too deeply", "invalid YAML")


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(_mutated())
def test_any_edit_of_a_sweep_file_loads_or_is_refused_in_one_line(text):
    with mock.patch.object(spec, "MAX_RUNS", 6):
        try:
            sweep = load_sweep(text, source=SOURCE)
        except ConfigError as error:
            message = str(error)
            assert "\n" not in message, message
            assert message.startswith(SOURCE), message
            assert re.match(rf"{re.escape(SOURCE)}( \(base\))? line \d+", message) \
                or re.match(rf"{re.escape(SOURCE)}: run \d+ of \d+ \(", message) \
                or any(what in message for what in _WHOLE_FILE), message
            return
    assert 1 <= len(sweep.runs) <= 6


@pytest.mark.parametrize("draws, expected", [
    ("{low: -1e308, high: 1e308, count: 2}", "axes[0].random.high = 1e308: must be less than "
     "1.79769e+308 above low = -1e+308 (the widest range drawn from)"),
    ("{choices: [8, 12], count: 100000000000000000000}", "axes[0].random.count = "
     "100000000000000000000: must be an integer within 1 and 5000 (a sweep has at most 5000 "
     "runs)"),
    ("{choices: [8, 12], count: 5001}", "axes[0].random.count = 5001: must be an integer "
     "within 1 and 5000"),
    ("{low: 1, high: 2, count: 5001}", "axes[0].random.count = 5001: must be an integer within "
     "1 and 5000"),
    ("{choices: [8, 12], count: 0}", "axes[0].random.count = 0: must be an integer within 1 "
     "and 5000"),
    ("{choices: [8, 12], count: true}", "axes[0].random.count = true: must be an integer "
     "within 1 and 5000"),
])
def test_a_random_axis_beyond_what_can_be_drawn_is_refused_naming_the_field(draws, expected):
    """A range wider than the largest float, and a count of choices beyond a sweep's runs,
    refused before any draw (a count of 1e20 choices was an array too large to allocate)."""
    text = f"base: paper\nseed: 0\naxes:\n- key: task.squeeze_force\n  random: {draws}\n"
    with pytest.raises(ConfigError) as refused:
        load_sweep(text, source=SOURCE)
    assert str(refused.value).startswith(f"{SOURCE} line 5: {expected}"), refused.value


def test_a_task_refused_is_shown_whole_and_its_file_named(tmp_path):
    """A task value whose text holds ": " is shown whole, and the refusal of a task file names
    that file and its line."""
    (tmp_path / "bad.yaml").write_text("base: paper\nplant: 3\n")
    axes = "axes: [{key: task.squeeze_force, values: [8]}]\n"

    def refusal(task: str) -> str:
        with pytest.raises(ConfigError) as refused:
            load_sweep(f"base: paper\nset: {{task: {task}}}\n{axes}", SOURCE, tmp_path)
        return str(refused.value)

    assert refusal("{a: 1}") == (f"{SOURCE} line 2: set.task = {{a: 1}}: must name a task "
                                 f"({', '.join(task_names())}) or a scenario file")
    assert refusal("'x: y'").startswith(f"{SOURCE} line 2: set.task = 'x: y': not a task; ")
    assert refusal("bad.yaml") == (f"{SOURCE} line 2: set.task = bad.yaml: {tmp_path}/bad.yaml "
                                   f"line 2: plant = 3: must be a mapping with keys arms, ball, "
                                   f"grasp, environment, gravity, arm_models, formulation")


# ---------------------------------------------------------------------------------------------
# The command's options

class _Reached(Exception):
    """The sweep folder was about to be opened: every option was accepted."""


_OPTIONS = ["--workers", "--connect-timeout", "--scheduler", "--metrics", "--layout",
            "--figure-format", "--plot", "--figures", "--no-figures", "--overwrite",
            "--no-progress"]
_FLAGS = {"--figures", "--no-figures", "--overwrite", "--no-progress"}
_OPTION_VALUES = st.one_of(
    st.integers(-10, 20).map(str),
    st.floats().map(repr),
    st.text(max_size=8),
    st.sampled_from(["nan", "inf", "-inf", "1e999", "1e-300", "0", "1", "2", "1_0", " 3 ",
                     "9" * 5000, "", " ", "a\nb", "\x00", "tcp://127.0.0.1:9", "127.0.0.1:9",
                     "scheduler.json", "png", "pdf", "svg", "jpg", "auto", "lines", "heatmap",
                     "contact.contact_force_N", "status", "error", "run", "task.squeeze_force",
                     ",", "contact.contact_force_N,nothing", "free.object_position_error_m,",
                     "--workers", "-5"]),
)


@st.composite
def _options(draw) -> list[str]:
    argv = []
    for _ in range(draw(st.integers(0, 4))):
        option = draw(st.sampled_from(_OPTIONS))
        argv.append(option)
        if option not in _FLAGS and (option != "--plot" or draw(st.booleans())):
            argv.append(draw(_OPTION_VALUES))
    return argv


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(options=_options(), with_sweep=st.booleans(), with_out=st.booleans())
def test_any_options_are_accepted_or_refused_in_one_line(tmp_path, capsys, monkeypatch,
                                                         options, with_sweep, with_out):
    """A sweep about to open its folder has had every option accepted: it stops there (the
    folder of ``--plot DIR`` is the real one, looked up from the test's own folder)."""
    from drake_coop.cli import main
    from drake_coop.studies.sweep import runner

    monkeypatch.chdir(tmp_path)
    path = tmp_path / "one_run.yaml"
    path.write_text("base: paper\naxes:\n- key: task.squeeze_force\n  values: [8]\n")
    out = tmp_path / "out"
    argv = ["sweep", *([str(path)] if with_sweep else []), *(["--out", str(out)] if with_out
                                                             else []), *options]
    capsys.readouterr()
    with mock.patch.object(runner, "SweepFolder", mock.Mock(open=mock.Mock(side_effect=_Reached))):
        try:
            code = main(argv)
        except _Reached:
            return
        except SystemExit as exit_status:  # argparse's refusal: usage, then one line
            assert exit_status.code == 2, argv
            error = capsys.readouterr().err
            assert re.match(r"drake-coop( sweep)?: error: ", error.splitlines()[-1]), \
                (argv, error)
            assert "Traceback" not in error, error
            return
    error = capsys.readouterr().err
    assert code == 2, (argv, code, error)
    assert error.startswith("drake-coop: error: ") and error.count("\n") == 1, (argv, error)
    assert sorted(entry.name for entry in tmp_path.iterdir()) == ["one_run.yaml"], argv
