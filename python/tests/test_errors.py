"""Bad input raises ocp.InputError with the command line's file:line:column message."""

import re

import pytest

import ocp
from conftest import SQUAT


def write(tmp_path, text):
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    return p


def test_an_unknown_field_names_file_line_and_field(tmp_path):
    src = SQUAT.read_text().replace("    tf: 0.5\n", "    tff: 0.5\n", 1)
    p = write(tmp_path, src.replace("../models/", str(SQUAT.parent.parent / "models") + "/"))
    line = 1 + src.splitlines().index("    tff: 0.5")
    with pytest.raises(ocp.InputError) as e:
        ocp.solve(p)
    msg = str(e.value)
    assert f"{p}:{line}:" in msg and "tff" in msg
    assert isinstance(e.value, ocp.OcpError)
    # `check` reads the file the same way
    with pytest.raises(ocp.InputError, match=re.escape(f"{p}:{line}:")):
        ocp.check(p)


def test_a_missing_file_is_an_input_error(tmp_path):
    with pytest.raises(ocp.InputError, match="nothere.yaml"):
        ocp.solve(tmp_path / "nothere.yaml")


def test_a_bad_setting_is_blamed_on_the_setting():
    with pytest.raises(ocp.InputError) as e:
        ocp.solve(SQUAT, set={"phases.down.states.q9.final": 1.0})
    msg = str(e.value)
    assert "phases.down.states.q9.final" in msg and "q9" in msg and "did you mean `q1`" in msg
    assert "/tmp/" not in msg.split("with set")[0]
    with pytest.raises(ocp.InputError, match="phases.down.tff"):
        ocp.solve(SQUAT, set={"phases.down.tff": 0.6})
    with pytest.raises(ocp.InputError, match="a list of values is a sweep"):
        ocp.solve(SQUAT, set={"phases.down.tf": "0.5,0.6"})
    with pytest.raises(ocp.InputError, match="expected a number"):
        ocp.solve(SQUAT, set={"phases.down.tf": [0.5]})


def test_bad_arguments_name_the_argument():
    with pytest.raises(ocp.InputError, match="scheme"):
        ocp.solve(SQUAT, scheme="gauss")
    with pytest.raises(ocp.InputError, match="--points"):
        ocp.solve(SQUAT, points=0)
    with pytest.raises(ocp.InputError, match="method"):
        ocp.simulate(SQUAT, "unused", controls="unused", method="leapfrog")


def test_asking_for_a_missing_series_lists_the_names(squat):
    with pytest.raises(ocp.InputError, match="no phase `middle`.*down, up"):
        squat.time("middle")
    with pytest.raises(ocp.InputError, match="no output `F_XYZ`.*F_VAS"):
        squat.output("down", "F_XYZ")
