"""The command line's contract: every bad input is one line naming the field, exit status 2, no
traceback, nothing simulated or written; a run's exit status says whether its commands were met
(0 met, 3 missed, 1 failed); a user's files are never deleted or replaced."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scenarios import quick_options

from drake_coop.cli import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_MET, EXIT_MISSED, main
from drake_coop.config.scenario import Scenario, scenario_yaml

DEFAULT = scenario_yaml(Scenario())


def _scenario_file(tmp_path: Path, text: str, name: str = "s.yaml") -> str:
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    return str(path)


def _edited(pattern: str, replacement: str, text: str = DEFAULT) -> str:
    edited, count = re.subn(pattern, replacement, text, count=1, flags=re.MULTILINE)
    assert count == 1, pattern
    return edited


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("drake-coop: error: "), err
    assert "\n" not in err and "Traceback" not in err, err
    return err


# ---------------------------------------------------------------------------------------------
# One error contract


@pytest.mark.parametrize("text, expected", [
    ("", r"empty"),
    ("# only a comment\n", r"empty"),
    ("plant: [1, 2\n", r"line \d+"),                                           # syntax error
    ("plant:\n\tarms: []\n", r"line 2"),                                       # a tab
    (DEFAULT + "---\n" + DEFAULT, r"a second YAML document"),
    (_edited(r"^  rate: 1000\.0$", "  rate: !!python/object:os.system {}"), r"controller\.rate"),
    (_edited(r"^  rate: 1000\.0$", "  rate: fast"), r"controller\.rate = fast"),
    (_edited(r"^    kp: \[700\.0, 700\.0", "    kp: [700.0, fast"), r"controller\.motion\.kp\[1\]"),
    (_edited(r"^  rate: 1000\.0$", "  rate: 1000.0\n  speed: 3"), r"controller\.speed"),
    (_edited(r"^  rate: 1000\.0\n", ""), r"controller\.rate: missing"),
    (_edited(r"^  motion_end: 0\.5$", "  motion_end: 0.5\n  motion_end: 0.6"),
     r"task\.motion_end: given twice"),
    (_edited(r"^  - name: arm1$", "  - name: " + "a" * 100_000), r"plant\.arms\[0\]\.name"),
    (_edited(r"deg: \[0\.0, 0\.0, 0\.0\]", "deg: [.nan, 0.0, 0.0]"),
     r"plant\.arms\[0\]\.base_pose\.rotation\.deg\[0\] = \.nan: must be a finite number"),
    (_edited(r"^  rate: 1000\.0$", "  rate: 1.0"), r"controller\.rate = 1: must be within"),
    (_edited(r"^  rate: 1000\.0$", "  rate: 0.01"), r"controller\.rate = 0\.01: must be within"),
    (_edited(r"^    kp: \[700\.0", "    kp: [-700.0"), r"controller\.motion\.kp = \[-700"),
    (_edited(r"^    radius: 0\.1$", "    radius: -0.1"), r"plant\.ball\.radius = -0\.1"),
    (_edited(r"^  gravity: 9\.81$", "  gravity: -1.0"), r"plant\.gravity = -1"),
])
def test_bad_input_is_one_line_naming_the_field_and_exit_status_2(tmp_path, capsys, text,
                                                                 expected):
    out = tmp_path / "out"
    assert main(["run", _scenario_file(tmp_path, text), "--out", str(out)]) == EXIT_BAD_INPUT
    err = _one_line_error(capsys)
    assert re.search(expected, err), err
    assert "np.float64" not in err
    assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]  # nothing written beside it either


def test_files_that_are_not_scenarios_are_refused(tmp_path, capsys):
    for path in (tmp_path, tmp_path / "missing.yaml",
                 _scenario_file(tmp_path, b"plant: \xff\xfe\n", "latin.yaml")):
        assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
        _one_line_error(capsys)


def test_the_plant_file_config_prints_is_one_demo_accepts(tmp_path, capsys):
    assert main(["config", "--plant"]) == EXIT_MET
    plant = _scenario_file(tmp_path, capsys.readouterr().out, "plant.yaml")
    assert main(["demo", plant, "--duration", "0.02"]) == EXIT_MET
    assert "measured wrench" in capsys.readouterr().out


def test_demo_has_the_same_contract(tmp_path, capsys):
    assert main(["demo", _scenario_file(tmp_path, "ball:\n  radius: -1.0\n", "p.yaml")]) == 2
    assert "ball.radius = -1" in _one_line_error(capsys)
    assert main(["demo", _scenario_file(tmp_path, "ball:\n  raduis: 1\n", "q.yaml")]) == 2
    assert "ball.raduis" in _one_line_error(capsys)
    assert main(["demo", "--duration", "1e9"]) == 2
    assert "--duration" in _one_line_error(capsys)


# ---------------------------------------------------------------------------------------------
# The exit status says whether the commands were met


def test_exit_status_met_missed_failed(tmp_path, capsys):
    short = _edited(r"^  duration: 1\.0$", "  duration: 0.6")       # contact force unreached
    assert main(["run", _scenario_file(tmp_path, short), "--out", str(tmp_path / "short"),
                 "--no-progress"]) == EXIT_MISSED
    out = capsys.readouterr().out
    assert re.search(r"commands missed: .*contact\.contact_force \(not reached", out)
    assert '"status": "missed"' in (tmp_path / "short" / "summary.json").read_text()

    # 100 N of sensor noise: a disturbance, outside the checked loop (a 3000 N squeeze did this
    # until the run checked the loop held with its squeeze, and now refuses it: exit 2)
    noisy = _edited(r"^    noise_force_N: 0\.0$", "    noise_force_N: 100.0", short)
    assert main(["run", _scenario_file(tmp_path, noisy, "c.yaml"), "--out",
                 str(tmp_path / "noisy"), "--no-progress"]) == EXIT_FAILED
    assert "TorqueLimitError" in capsys.readouterr().err
    assert '"status": "failed"' in (tmp_path / "noisy" / "summary.json").read_text()


# ---------------------------------------------------------------------------------------------
# A user's data is never lost


def test_out_refusals_come_before_the_simulation(tmp_path, capsys, monkeypatch):
    """--out . and a folder that is not a result are refused, with --overwrite too, and nothing
    in them is touched (none is emptied)."""
    thesis = tmp_path / "my_thesis"
    thesis.mkdir()
    (thesis / "chapter1.tex").write_text("precious")
    monkeypatch.chdir(tmp_path)
    for out in (".", str(thesis), str(thesis / "chapter1.tex"),
                str(thesis / "chapter1.tex" / "below")):
        assert main(["run", "--out", out, "--overwrite"]) == EXIT_BAD_INPUT
        assert _one_line_error(capsys).startswith("drake-coop: error: --out ")
    assert (thesis / "chapter1.tex").read_text() == "precious"
    assert sorted(os.listdir(tmp_path)) == ["my_thesis"]


# ---------------------------------------------------------------------------------------------
# Fuzz: mutations of the default scenario file never crash the CLI


def _mutations():
    lines = DEFAULT.splitlines(keepends=True)
    index = st.integers(0, len(lines) - 1)
    scalar = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                       st.sampled_from(["fast", "", "~", "[]", "{}", "!Nope {}", "!!python/name:os",
                                        "yes", "0x10", "1e999", "-0.0", "*a", "&a 1"]),
                       st.integers(-10**6, 10**6).map(str))

    @st.composite
    def mutate(draw):
        edited = list(lines)
        for _ in range(draw(st.integers(1, 3))):
            i = draw(index)
            kind = draw(st.sampled_from(["delete", "duplicate", "retype", "tag", "tab",
                                         "truncate"]))
            if kind == "delete":
                edited[i] = ""
            elif kind == "duplicate":
                edited[i] = edited[i] * 2
            elif kind == "retype" and ":" in edited[i]:
                key = edited[i].split(":", 1)[0]
                edited[i] = f"{key}: {draw(scalar)}\n"
            elif kind == "tag" and ":" in edited[i]:
                key, value = edited[i].split(":", 1)
                edited[i] = f"{key}: !Foo {value}"
            elif kind == "tab":
                edited[i] = "\t" + edited[i]
            elif kind == "truncate":
                edited = edited[:i]
                break
        return "".join(edited)

    return mutate()


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(text=_mutations())
def test_fuzzed_scenario_files_never_crash_the_cli(tmp_path_factory, text):
    """A mutated file gives exit status 0, 1, 2 or 3, never a traceback; no left-over staging
    folder, no half-written output, and the file itself is never touched."""
    folder = tmp_path_factory.mktemp("fuzz")
    path = _scenario_file(folder, text)
    out = folder / "out"
    code = subprocess_free_main(["run", path, "--out", str(out), "--no-progress"])
    assert code in (EXIT_MET, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_MISSED)
    assert Path(path).read_text() == text
    entries = sorted(os.listdir(folder))
    if code == EXIT_BAD_INPUT:
        assert entries == ["s.yaml"], entries
    else:
        assert entries == ["out", "s.yaml"], entries
        assert (out / "manifest.json").is_file()


def subprocess_free_main(argv) -> int:
    """``main`` in this process; any exception escaping it is a traceback a user would see."""
    return main(argv)


def test_the_installed_command_prints_no_traceback(tmp_path):
    """The entry point itself, in a fresh process, on a bad file."""
    bad = _scenario_file(tmp_path, "plant: [\n")
    done = subprocess.run([sys.executable, "-m", "drake_coop.cli", "run", bad, "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == EXIT_BAD_INPUT
    assert "Traceback" not in done.stderr and done.stderr.count("\n") == 1, done.stderr


# ---------------------------------------------------------------------------------------------
# Interrupts and standard output

#: A command in a fresh process whose Ctrl-C raises KeyboardInterrupt, whatever the disposition
#: of SIGINT the test runner hands down (a runner that ignores it would pass that on).
_INTERRUPTIBLE = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
                  "from drake_coop.cli import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("command, under_way", [
    (["run", "--no-progress"], 1.0),  # checking or simulating (about 3 s in all)
    # 5 s simulated: the runs are going when the interrupt comes, on a quiet machine or a busy one
    (["compare", "--controllers", "HeckCascade,MotionControlOnly", "--workers", "2", "--set",
      "simulation.duration=5"], 6.0),
])
def test_ctrl_c_is_one_line_exit_130_and_leaves_nothing(tmp_path, command, under_way):
    import signal
    import time

    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-c", _INTERRUPTIBLE, *command, "--out", str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    deadline = time.monotonic() + 120
    while not any(name.startswith(".out.staging") for name in os.listdir(tmp_path)):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()
        time.sleep(0.05)
    time.sleep(under_way)  # the compare's runs are building their diagrams by then
    os.killpg(process.pid, signal.SIGINT)  # as the terminal does: the whole process group
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if not line.startswith("compare: [")]
    assert lines == [f"drake-coop: {command[0]} interrupted"], stderr  # (and a run's progress)
    assert os.listdir(tmp_path) == []


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full here")
def test_an_output_that_cannot_be_written_is_one_line_exit_1():
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "drake_coop.cli", "config"], stdout=full,
                              stderr=subprocess.PIPE, text=True, timeout=120)
    assert done.returncode == EXIT_FAILED
    assert done.stderr == ("drake-coop: error: cannot write the output: No space left on "
                           "device\n")


def test_check_samples_are_bounded(capsys):
    assert main(["check", "--samples", "1000000"]) == EXIT_BAD_INPUT
    assert re.fullmatch(r"drake-coop: error: samples \(--samples\) = 1000000: must be an integer "
                        r"within \[0, 20\] .*", _one_line_error(capsys))


def test_meshcat_stays_up_after_the_run_until_ctrl_c(tmp_path):
    import signal
    import time
    import urllib.request

    out = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-c", _INTERRUPTIBLE, "run", "--meshcat", "--no-progress", "--out",
         str(out), *quick_options()],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    lines = []
    for line in process.stdout:  # the summary, then the line that says it stays
        lines.append(line)
        if line.startswith("Meshcat keeps the run at "):
            break
    assert lines and lines[-1].startswith("Meshcat keeps the run at "), (lines,
                                                                         process.stderr.read())
    url = lines[-1].split(" at ", 1)[1].split(";")[0]
    time.sleep(1.0)
    assert process.poll() is None  # still serving
    with urllib.request.urlopen(url, timeout=10) as page:
        assert page.status == 200
    assert (out / "replay.html").is_file()
    os.killpg(process.pid, signal.SIGINT)
    process.communicate(timeout=60)
    assert process.returncode in (EXIT_MET, EXIT_MISSED)  # the run's own status, not 130


def test_help_is_plain_text_with_examples(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    assert "``" not in text and "examples:" in text and "130 interrupted" in text
