"""A configuration file is read strictly: every bad input is ONE ConfigError line naming the field
by its dotted path, the value as written and what is allowed (drake_coop.config.loader)."""

import os
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import drake_coop.config.loader as config_file
from drake_coop.config.controllers import controller_names
from drake_coop.config.loader import MAX_FILE_BYTES, load_typed, read_config_text
from drake_coop.config.messages import SHOWN_LENGTH, show
from drake_coop.config.scenario import Scenario, _schema, scenario_yaml
from drake_coop.config.schema import MAX_LIST_LENGTH, MAX_STRING_LENGTH
from drake_coop.errors import ConfigError

DEFAULT = scenario_yaml(Scenario())
RPY = r"rotation: !Rpy\n        deg: \[0\.0, 0\.0, 0\.0\]"  # arm1's base rotation


def _edited(pattern: str, replacement: str, text: str = DEFAULT) -> str:
    edited, count = re.subn(pattern, lambda _: replacement, text, count=1, flags=re.MULTILINE)
    assert count == 1, pattern
    return edited


def _line_of(text: str, snippet: str, occurrence: int = 1) -> int:
    """The line (from 1) of the ``occurrence``-th line of ``text`` that contains ``snippet``."""
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if snippet in line]
    return lines[occurrence - 1]


def _load(text: str):
    return load_typed(text, _schema(), "s.yaml")


def _refused(text: str) -> str:
    """The message load_typed refuses ``text`` with; it must be one line naming the source."""
    with pytest.raises(ConfigError) as info:
        _load(text)
    message = str(info.value)
    assert len(message.splitlines()) == 1 and "\n" not in message, message
    assert message.startswith("s.yaml"), message
    assert "np.float64" not in message and "Traceback" not in message, message
    return message


def test_the_default_scenario_loads_to_what_drake_builds():
    loaded = _load(DEFAULT)
    assert isinstance(loaded, Scenario)
    assert scenario_yaml(loaded) == DEFAULT


def test_messages_name_the_line_the_dotted_path_and_the_value_as_written():
    text = _edited(r"kp: \[700\.0, 700\.0", "kp: [700, fast")
    message = _refused(text)
    assert message == (f"s.yaml line {_line_of(text, 'kp:')}: controller.motion.kp[1] = fast: "
                       f"must be a number")


# ---------------------------------------------------------------------------------------------
# YAML syntax and the document


@pytest.mark.parametrize("text, match", [
    (_edited(r"^  rate: 1000\.0$", "\trate: 1000.0"),
     r"^s\.yaml line \d+ column 1: invalid YAML: found character '\\t' that cannot start any "
     r"token.*not tabs$"),
    (_edited(r"kp: \[700\.0, ", "kp: [700.0, : "), r"^s\.yaml line \d+ column \d+: invalid YAML: "),
    (_edited(r"^task:$", "task: {"), r"^s\.yaml line \d+ column \d+: invalid YAML: "),
    ("a: &x 1\nb: &x 2\n", r"found duplicate anchor 'x'; first occurrence \(line 1\), second "
                          r"occurrence \(line 2\)"),
    ("a: *nowhere\n", r"line 1 column 4: invalid YAML: found undefined alias 'nowhere'"),
    ("a: b\x07\n", r"^s\.yaml line 1: character U\+0007 is not allowed in a YAML file$"),
    (DEFAULT + "---\nplant: {}\n", r"line \d+: a second YAML document; the file must hold "
                                   r"exactly one"),
    ("", r"^s\.yaml: no YAML content"),
    ("# only a comment\n\n", r"^s\.yaml: no YAML content"),
    ("---\n", r"^s\.yaml: no YAML content"),
    ("- plant\n- task\n", r"^s\.yaml line 1: the root = \(a list\): must be a mapping with keys "
                          r"plant, controller, task, simulation, faults$"),
    ("just text\n", r"the root = just text: must be a mapping"),
    ("!Scenario\n" + DEFAULT, r"the root = \(a mapping\): must be a mapping .*\(and no tag\)$"),
    ("[" * 50_000, r"^s\.yaml: nested too deeply$"),
])
def test_malformed_yaml_is_one_line_with_line_and_column(text, match):
    assert re.search(match, _refused(text))


# ---------------------------------------------------------------------------------------------
# Tags


def test_an_unknown_controller_tag_lists_the_registered_controllers():
    message = _refused(_edited(r"^controller: !HeckCascade$", "controller: !Foo"))
    assert re.search(r"line \d+: controller = !Foo: tag not allowed here; allowed tags: ", message)
    assert message.endswith(", ".join(f"!{name}" for name in controller_names()))


@pytest.mark.parametrize("tag", ["!!python/object/apply:os.system", "!!python/name:os.system",
                                 "!!python/object:drake_coop.config.scenario.Scenario", "!Foo",
                                 "!!binary", "!HeckCascade"])
def test_a_tag_where_no_union_is_is_refused(tag):
    message = _refused(_edited(r"^  rate: 1000\.0$", f"  rate: {tag} 1000.0"))
    assert re.search(rf"line \d+: controller\.rate = {re.escape(tag)}: tag not allowed here "
                     rf"\(this field takes no tag; it must be a number\)$", message)


def test_python_tags_on_a_union_field_list_its_tags():
    message = _refused(_edited(RPY, "rotation: !!python/object/apply:os.system [ls]"))
    assert ("plant.arms[0].base_pose.rotation = !!python/object/apply:os.system: tag not allowed "
            "here; allowed tags: !Identity, !Rpy, !AngleAxis, !Uniform") in message


@pytest.mark.parametrize("replacement", [
    "rotation: !Identity {}", "rotation: !Uniform {}",
    "rotation: !AngleAxis {angle_deg: 10, axis: [0, 0, 1]}",
    "rotation: !AngleAxis {angle_deg: !Uniform {min: 0, max: 1}, axis: [0, 0, 1]}",
    "rotation: !Rpy {deg: !UniformVector {min: [0, 0, 0], max: [1, 1, 1]}}",
])
def test_tags_that_select_a_union_member_are_read_as_drake_reads_them(replacement):
    loaded = _load(_edited(RPY, replacement))
    assert isinstance(loaded, Scenario)


@pytest.mark.parametrize("replacement, match", [
    ("rotation: !Identity", r"rotation = !Identity: the tag must be followed by a mapping "
                            r"\(!Identity \{\.\.\.\}, or !Identity \{\} when it has no keys\)"),
    ("rotation: {deg: [1, 2, 3]}", r"rotation\.deg: unknown key; allowed keys: \(none\) \(an "
                                   r"untagged mapping here is read as !Identity; the tags are "
                                   r"!Identity, !Rpy, !AngleAxis, !Uniform\)"),
    ("rotation: 5", r"rotation = 5: must be a mapping tagged one of !Identity, !Rpy"),
    ("rotation: !AngleAxis {angle_deg: fast, axis: [1, 0, 0]}",
     r"rotation\.angle_deg = fast: must be a number, or a mapping tagged one of !Deterministic, "
     r"!Gaussian, !Uniform, !UniformDiscrete$"),
    ("rotation: !Rpy {deg: !Deterministic {value: 1}}",
     r"rotation\.deg = !Deterministic: tag not allowed here; allowed tags: !DeterministicVector, "
     r"!GaussianVector, !UniformVector$"),
    ("rotation: !Rpy {deg: !_InvalidVariantSelectionDeterministic {}}",
     r"rotation\.deg = !_InvalidVariantSelectionDeterministic: tag not allowed here"),
])
def test_union_values_are_checked_by_their_tag(replacement, match):
    message = _refused(_edited(RPY, replacement))
    assert re.search(r"line \d+: plant\.arms\[0\]\.base_pose\." + match, message), message


def test_standard_scalar_tags_are_fine():
    text = _edited(r"^  gravity: 9\.81$", "  gravity: !!float 9.81")
    loaded = _load(_edited(r"^  duration: 1\.0$", "  duration: !!str 1.0", text))
    assert scenario_yaml(loaded) == DEFAULT


# ---------------------------------------------------------------------------------------------
# Keys


def test_unknown_key_lists_the_allowed_keys():
    text = _edited(r"^  motion_end: 0\.5$", "  motion_end: 0.5\n  speed: 3")
    assert _refused(text) == (
        f"s.yaml line {_line_of(text, 'speed')}: task.speed: unknown key; allowed keys: "
        f"final_position, rotation_axis, rotation_deg, motion_start, motion_end, "
        f"touchdown_speed, squeeze_force, squeeze_start, squeeze_end, contact_force, "
        f"contact_start, contact_end, segments")


def test_missing_keys_are_named():
    assert re.search(r"^s\.yaml line \d+: task\.motion_end: missing$",
                     _refused(_edited(r"^  motion_end: 0\.5\n", "")))
    text = DEFAULT.replace("  rate: 1000.0\n", "", 1).replace("  max_saturation_time: 0.01\n", "")
    assert _refused(text).endswith(": controller.rate: missing (also missing: "
                                   "max_saturation_time)")


def test_the_arm_model_and_the_plant_formulation_may_be_left_out():
    assert "    model: drake_coop_arm\n" in DEFAULT and "  formulation:\n" in DEFAULT
    formulation = re.search(r"^  formulation:\n(    .*\n)+", DEFAULT, re.M).group(0)
    without = DEFAULT.replace("    model: drake_coop_arm\n", "").replace(formulation, "")
    assert " model: drake_coop_arm" not in without and " time_step: 0.0" not in without
    assert scenario_yaml(_load(without)) == DEFAULT
    assert re.search(r"^s\.yaml line \d+: plant\.formulation\.time_step: missing",
                     _refused(DEFAULT.replace("    time_step: 0.0\n", "", 1)))


def test_optional_fields_may_be_left_out_or_null():
    with_frame = _edited(r"translation: \[0\.35, 0\.0, 0\.55\]",
                         "base_frame: null\n      translation: [0.35, 0.0, 0.55]")
    assert scenario_yaml(_load(with_frame)) == DEFAULT
    assert _load(_edited(r"base_frame: null", "base_frame: world", with_frame)) is not None


def test_a_key_given_twice_names_both_lines():
    text = _edited(r"^  motion_end: 0\.5$", "  motion_end: 0.5\n  squeeze_force: 10.0\n"
                                            "  motion_end: 0.6")
    first, second = _line_of(text, "motion_end"), _line_of(text, "motion_end", 2)
    assert _refused(text) == (f"s.yaml line {second}: task.motion_end: given twice "
                              f"(lines {first} and {second})")


@pytest.mark.parametrize("replacement, match", [
    ("  1: 9.81", r"plant\.1: a key must be a string$"),
    ("  true: 9.81", r"plant\.true: a key must be a string$"),
    ("  ? [1, 2]\n  : 9.81", r"plant\.\[1, 2\]: a key must be a string$"),
    ("  <<: {gravity: 9.81}", r"plant\.<<: merge keys are not supported"),
])
def test_keys_must_be_strings_and_merge_keys_are_refused(replacement, match):
    assert re.search(r"^s\.yaml line \d+: " + match,
                     _refused(_edited(r"^  gravity: 9\.81$", replacement)))


def test_anchors_and_aliases_of_whole_values_are_read_as_pyyaml_reads_them():
    text = "_gains: &kp [700.0, 700.0, 700.0, 700.0, 700.0, 700.0]\n" + _edited(
        r"kp: \[700\.0.*\]$", "kp: *kp")
    assert scenario_yaml(_load(text)) == DEFAULT
    text = "_rpy: &level !Rpy {deg: [0.0, 0.0, 0.0]}\n" + _edited(RPY, "rotation: *level")
    assert scenario_yaml(_load(text)) == DEFAULT
    bad = "_rpy: &tilted !Rpy {deg: [0.0, 0.0]}\n" + _edited(RPY, "rotation: *tilted")
    assert "plant.arms[0].base_pose.rotation.deg = [0.0, 0.0]: must be 3 numbers" in _refused(bad)
    assert "_x = !Foo: tag not allowed here" in _refused("_x: !Foo 1\n" + DEFAULT)


# ---------------------------------------------------------------------------------------------
# Values, by type


@pytest.mark.parametrize("value", ["nan", ".nan", ".NaN", "inf", "-.inf", "1e999", "'1e999'",
                                   "1.0e+999", "1" + "0" * 5000])
def test_every_number_is_finite(value):
    message = _refused(_edited(RPY, f"rotation: !Rpy {{deg: [0.0, {value}, 0.0]}}"))
    assert re.search(rf"line \d+: plant\.arms\[0\]\.base_pose\.rotation\.deg\[1\] = "
                     rf"{re.escape(value[:39])}.*: must be a finite number$", message)
    assert "must be a finite number" in _refused(_edited(r"^  gravity: 9\.81$",
                                                         f"  gravity: {value}"))


@pytest.mark.parametrize("value, shown", [
    ("fast", "fast"), ("true", "true"), ("[1]", "[1]"), ("{a: 1}", "{a: 1}"), ("", "(empty)"),
    ("~", "~"), ("2001-01-01", "2001-01-01"), ("'0x10'", "'0x10'"), ("!!float abc", "!!float abc"),
])
def test_a_float_is_a_number_never_a_bool(value, shown):
    assert _refused(_edited(r"^  gravity: 9\.81$", f"  gravity: {value}")).endswith(
        f": plant.gravity = {shown}: must be a number")


@pytest.mark.parametrize("value, expected", [
    ("1e4", 1e4), ("'2.5'", 2.5), ("10", 10.0), ("1_000", 1000.0), ("!!float 3", 3.0)])
def test_a_float_is_read_as_drake_converts_it(value, expected):
    loaded = _load(_edited(r"^  gravity: 9\.81$", f"  gravity: {value}"))
    assert loaded.plant.gravity == expected and type(loaded.plant.gravity) is float


@pytest.mark.parametrize("value", ["yes", "True", "on", "1", "!!bool yes", "'yes'"])
def test_a_bool_is_true_or_false(value):
    text = _edited(r"compensate_grasp_compliance: true", f"compensate_grasp_compliance: {value}")
    assert _refused(text).endswith(
        f": controller.compensate_grasp_compliance = {value}: must be true or false")


def test_strings_are_bounded_and_plain():
    long_name = _edited(r"- name: arm1$", "- name: " + "a" * 100_000)
    assert re.search(rf"line \d+: plant\.arms\[0\]\.name = a{{39}}…: must be at most "
                     rf"{MAX_STRING_LENGTH} characters \(it has 100000\)$", _refused(long_name))
    assert _refused(_edited(r"- name: arm2$", "- name: 123")).endswith(
        "plant.arms[1].name = 123: must be a string (to give the text 123 as a string, quote it)")
    control = _edited(r"semi_explicit_euler", '"semi\\x07"')
    assert _refused(control).endswith(
        r'simulation.simulator.integration_scheme = "semi\x07": must not contain control '
        r"characters (it holds \x07)")
    assert _refused(_edited(r"- name: arm1$", "- name:")).endswith(
        "plant.arms[0].name = (empty): must be a string")


def test_lists_and_vectors():
    too_long = ", ".join(["700.0"] * (MAX_LIST_LENGTH + 1))
    assert re.search(rf"controller\.motion\.kp = \[700\.0, .*…: must have at most "
                     rf"{MAX_LIST_LENGTH} items \(it has {MAX_LIST_LENGTH + 1}\)$",
                     _refused(_edited(r"kp: \[.*\]$", f"kp: [{too_long}]")))
    assert _refused(_edited(r"kp: \[.*\]$", "kp: 700.0")).endswith(
        "controller.motion.kp = 700.0: must be a list (a YAML sequence)")
    ball = r"translation: \[0\.35, 0\.0, 0\.55\]"
    assert _refused(_edited(ball, "translation: [0.35, 0.0, x]")).endswith(
        "plant.ball.initial_pose.translation[2] = x: must be a number")
    assert _refused(_edited(ball, "translation: [0.35, 0.0]")).endswith(
        "plant.ball.initial_pose.translation = [0.35, 0.0]: must be 3 numbers (it has 2)")
    assert _refused(_edited(ball, "translation: 3")).endswith(
        "plant.ball.initial_pose.translation = 3: must be a list of 3 numbers, or a mapping tagged "
        "one of !DeterministicVector, !GaussianVector, !UniformVector")
    assert _refused(_edited(ball, "translation: [0.35, true, 0.55]")).endswith(
        "plant.ball.initial_pose.translation[1] = true: must be a number")
    assert _refused(_edited(r"^  arms:$", "  arms: {}\n  xarms:")).endswith(
        "plant.arms = {}: must be a list (a YAML sequence)")
    assert _refused(_edited(r"^  ball:$", "  ball: 3\n  xball:")).endswith(
        "plant.ball = 3: must be a mapping with keys radius, mass, initial_pose")


def test_what_drake_still_refuses_is_wrapped_in_one_line(monkeypatch):
    def refuse(**_):
        raise RuntimeError("something\nDrake says")
    monkeypatch.setattr(config_file, "yaml_load_typed", refuse)
    assert _refused(DEFAULT) == "s.yaml: RuntimeError: something Drake says"


# ---------------------------------------------------------------------------------------------
# show()


def test_show_gives_plain_python_values_on_one_short_line():
    assert show(np.float64(-700.0)) == "-700.0"
    assert show(np.array([700.0, 700.0])) == "[700.0, 700.0]"
    assert show([np.float64(1.5), np.int64(2)]) == "[1.5, 2]"
    assert show("euler") == "'euler'"
    assert show(float("nan")) == "nan"
    assert show("a\nb") == r"'a\nb'"
    long = show("x" * 10_000)
    assert long.endswith("… (10000 characters)") and len(long) < 70
    assert len(show(np.zeros(1000))) == SHOWN_LENGTH


# ---------------------------------------------------------------------------------------------
# The file itself


def test_read_config_text_returns_the_text_of_a_good_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_bytes(b"\xef\xbb\xbf" + DEFAULT.encode())
    text = read_config_text(path)
    assert text == DEFAULT
    assert scenario_yaml(load_typed(text, _schema(), str(path))) == DEFAULT


def test_read_config_text_refuses_bad_files_in_one_line(tmp_path):
    def refused(path, what="scenario") -> str:
        with pytest.raises(ConfigError) as info:
            read_config_text(path, what)
        assert "\n" not in str(info.value)
        return str(info.value)

    assert refused(tmp_path / "none.yaml") == f"{tmp_path}/none.yaml: no such file"
    assert refused(tmp_path) == f"{tmp_path}: is a directory, not a scenario file"
    os.mkfifo(tmp_path / "fifo")
    assert refused(tmp_path / "fifo") == (f"{tmp_path}/fifo: not a regular file (a scenario "
                                          f"file must be one)")
    big = tmp_path / "big.yaml"
    with big.open("wb") as file:
        file.truncate(3_200_000)
    assert refused(big) == f"{big}: 3.2 MB; a scenario file is at most 1 MiB"
    big.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    assert refused(big, "plant") == (f"{big}: {MAX_FILE_BYTES + 1} bytes; a plant file is at "
                                     f"most 1 MiB")
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"plant:\n  name: caf\xe9\n")
    assert refused(latin) == (f"{latin} line 2: not UTF-8 text (byte 0xe9 at offset 18); save "
                              f"the file as UTF-8")
    empty = tmp_path / "empty.yaml"
    for content in (b"", b"\n   \n", b"# nothing\n  # here\n"):
        empty.write_bytes(content)
        assert refused(empty) == (f"{empty}: the scenario file is empty (drake-coop config "
                                  f"prints a full one)")


# ---------------------------------------------------------------------------------------------
# Property: any edit of a good file loads or is refused in one line, never anything else

_TAGS = ["!Foo", "!!python/object/apply:os.system", "!!python/name:os.system", "!HeckCascade",
         "!MotionControlOnly", "!Rpy", "!Identity", "!Gaussian", "!!float", "!!str", "!!int",
         "!!bool", "!!null", "!!binary", "!!map", "!!seq", "!!timestamp", "!", "&a", "*a", "<<:",
         "!<tag:x>", "!!python/object:"]
_SCALARS = st.one_of(
    st.text(max_size=20),
    st.floats().map(repr),
    st.integers().map(str),
    st.sampled_from(["nan", ".nan", "inf", "-.inf", "1e999", "yes", "~", "", "[1, x]", "{a: 1}",
                     "'q", '"', "- 1", "*a", "&a 1", "a" * 300, "1" * 5000, "=", "<<", "{}",
                     "[]", "|", ">", "%", "@", "`", "? x"]),
    st.lists(st.floats(), max_size=8).map(str),
)
#: A value after "key: ", or an item of a flow list.
_VALUE = re.compile(r"(?<=: )[^\n]+$|(?<=[\[ ])[^,\[\]\n ]+(?=[,\]])", re.MULTILINE)


@st.composite
def _mutated(draw) -> str:
    text = DEFAULT
    for _ in range(draw(st.integers(1, 3))):
        kind = draw(st.sampled_from(["delete", "duplicate", "scalar", "tag", "truncate", "tab",
                                     "character"]))
        lines = text.splitlines(keepends=True)
        at = draw(st.integers(0, len(text)))
        if kind in ("delete", "duplicate") and lines:
            i = draw(st.integers(0, len(lines) - 1))
            lines[i:i + 1] = [] if kind == "delete" else [lines[i], lines[i]]
            text = "".join(lines)
        elif kind in ("scalar", "tag") and (spans := [m.span() for m in _VALUE.finditer(text)]):
            start, end = draw(st.sampled_from(spans))
            new = (draw(_SCALARS) if kind == "scalar"
                   else f"{draw(st.sampled_from(_TAGS))} {text[start:end]}")
            text = text[:start] + new + text[end:]
        elif kind == "truncate":
            text = text[:at]
        elif kind == "tab":
            text = text[:at] + "\t" + text[at:]
        else:
            text = text[:at] + draw(st.characters()) + text[at:]
    return text


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_mutated())
def test_any_edit_loads_or_is_refused_in_one_line(text):
    try:
        loaded = _load(text)
    except ConfigError as error:
        message = str(error)
        assert "\n" not in message and len(message.splitlines()) == 1, message
        assert message.startswith("s.yaml"), message
    else:
        assert loaded is not None
