"""``jumplab domain``: outputs and bad input."""

import pandas as pd
import pytest
from click.testing import CliRunner

from cli.main import cli
from pipeline.model.params import ModelParams


@pytest.fixture()
def params_file(tmp_path):
    return ModelParams.for_table1_subject(1).to_toml(tmp_path / "s1.toml")


def test_domain_writes_three_files(tmp_path, params_file):
    out = tmp_path / "out"
    args = ["domain", "--params", str(params_file), "--x0", "-0.3:0.3:13", "--vx0", "0:1.5:4"]
    res = CliRunner().invoke(
        cli, [*args, "--controller", "none", "--controller", "buffer", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    grid = pd.read_csv(out / "domain.csv")
    assert list(grid.columns) == ["controller", "x0_m", "vx0_mps", "stable"]
    assert len(grid) == 2 * 13 * 4 and set(grid.stable) == {0, 1}
    bounds = pd.read_csv(out / "boundaries.csv")
    assert list(bounds.columns) == [
        "controller",
        "vx0_mps",
        "lower_x0_m",
        "upper_x0_m",
        "lower_clipped",
        "upper_clipped",
    ]
    # the -0.3..0.3 m grid holds every bound of these rows: a clipped bound is the grid edge
    edge = bounds["upper_x0_m"].isin([-0.3, 0.3]) | bounds["lower_x0_m"].isin([-0.3, 0.3])
    clipped = bounds["lower_clipped"] | bounds["upper_clipped"]
    assert (edge == clipped).all()
    assert list(bounds.controller.unique()) == ["none", "buffer"] and len(bounds) == 8
    assert (out / "domain.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # one controller: no controller column
    res = CliRunner().invoke(cli, [*args, "--out", str(tmp_path / "one")])
    assert res.exit_code == 0, res.output
    assert list(pd.read_csv(tmp_path / "one" / "domain.csv").columns) == [
        "x0_m",
        "vx0_mps",
        "stable",
    ]


@pytest.mark.parametrize(
    ("x0", "vx0", "controller", "needle"),
    [
        ("0:1", "0:1:3", "none", "--x0"),
        ("a:b:3", "0:1:3", "none", "--x0"),
        ("0:1:3", "1:0:3", "none", "--vx0"),
        ("0:1:3", "0:1:1", "none", "--vx0"),
        ("0:1:3", "0:1:2.5", "none", "--vx0"),
        ("0:1:3", "0:1:3", "sand", "--controller"),
    ],
)
def test_bad_input_exits_2_with_one_sentence(tmp_path, params_file, x0, vx0, controller, needle):
    args = ["domain", "--params", str(params_file), "--x0", x0, "--vx0", vx0]
    res = CliRunner().invoke(cli, [*args, "--controller", controller, "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    message = res.output.strip()
    assert needle in message and "\n" not in message and "Traceback" not in message
    assert not (tmp_path / "o").exists()


def test_bad_params_file_exits_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("mass_kg = 70\n", encoding="utf-8")
    res = CliRunner().invoke(
        cli,
        [
            "domain",
            "--params",
            str(bad),
            "--x0",
            "0:1:3",
            "--vx0",
            "0:1:3",
            "--out",
            str(tmp_path / "o"),
        ],
    )
    assert res.exit_code == 2 and "bad.toml" in res.output and "key" in res.output
