"""Bad vehicle and scenario files: one line naming file and key, exit 2, nothing written."""

import pytest

from flv_ros.tools.cli import main as cli_main
from tests.helpers_core import scenario_dict, vehicle_dict, write_yaml


def broken(kind: str, mutate):
    data = vehicle_dict() if kind == "vehicle" else scenario_dict()
    mutate(data)
    return data


CASES = [
    ("vehicle", lambda d: d["rigid"].pop("Cm_q"), "rigid.Cm_q", "missing key"),
    ("vehicle", lambda d: d["rigid"].__setitem__("m", "heavy"), "rigid.m", "must be a number"),
    ("vehicle", lambda d: d["modes"]["yaw"][2].__setitem__("zeta", -0.002),
     "modes.yaw[2].zeta", ">= 0"),
    ("vehicle", lambda d: d["flight_time_s"].__setitem__(2, 5.0), "flight_time_s[2]",
     "strictly increasing"),
    ("scenario", lambda d: d.pop("duration_s"), "duration_s", "missing key"),
    ("scenario", lambda d: d.__setitem__("seed", "abc"), "seed", "must be an integer"),
    ("scenario", lambda d: d.__setitem__("flight_time_start_s", 140.0), "flight_time_start_s",
     "outside"),
    ("scenario", lambda d: d["sensor"].__setitem__("rate_noise_rad_s", -1.0),
     "sensor.rate_noise_rad_s", ">= 0"),
]


@pytest.mark.parametrize(("kind", "mutate", "key", "text"), CASES)
def test_bad_file_gives_one_line_exit_2_and_writes_nothing(
    tmp_path, capsys, kind, mutate, key, text
):
    path = write_yaml(tmp_path / f"bad_{kind}.yaml", broken(kind, mutate))
    out = tmp_path / "out"
    rc = cli_main(["sim", f"--{kind}", str(path), "--out", str(out), "--quiet"])
    assert rc == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert str(path) in lines[0] and key in lines[0] and text in lines[0]
    assert not out.exists()


def test_unparsable_and_missing_files(tmp_path, capsys):
    bad = tmp_path / "v.yaml"
    bad.write_text("rigid: [unclosed\n")
    for path, text in ((bad, "not valid YAML"), (tmp_path / "nope.yaml", "file not found")):
        rc = cli_main(["sim", "--vehicle", str(path), "--out", str(tmp_path / "o")])
        err = capsys.readouterr().err
        assert rc == 2 and text in err and str(path) in err
    assert not (tmp_path / "o").exists()
