"""yadecal rsm / optimize / range through click's CliRunner."""
import json

import pandas as pd
import pytest
from click.testing import CliRunner

from _reference import REFERENCE
from yadecal.cli.main import main

BBD_CSV = str(REFERENCE / "bbdfo_sandstone_design.csv")
L25_CSV = str(REFERENCE / "l25_granite_design.csv")
FACTORS = "bond_strength_MPa,contact_modulus_GPa,stiffness_ratio"


def invoke(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_rsm_prints_tables_and_writes_json(tmp_path):
    out = tmp_path / "rsm.json"
    r = invoke("rsm", BBD_CSV, "--factors", FACTORS, "--responses", "ucs_MPa,youngs_modulus_GPa",
               "--json", str(out))
    assert r.exit_code == 0, r.output
    assert "Fit summary" in r.output and "ANOVA" in r.output and "Equation in actual factors" in r.output
    d = json.loads(out.read_text())
    y1 = d["ucs_MPa"]
    assert y1["model_f"] == pytest.approx(1480.09, abs=0.005)
    assert y1["adequate_precision"] == pytest.approx(113.49, abs=0.005)
    assert y1["cv_percent"] == pytest.approx(1.23, abs=0.005)
    assert y1["residual_ss"] == pytest.approx(16.62, abs=0.005)
    f = {row["term"]: row["f"] for row in y1["anova"]}
    assert f["AC"] == pytest.approx(19.53, abs=0.005) and f["B^2"] == pytest.approx(31.01, abs=0.005)
    assert set(d["youngs_modulus_GPa"]) >= {"r2", "adj_r2", "pred_r2", "model_p", "anova"}


def test_optimize_json_shape(tmp_path):
    out = tmp_path / "opt.json"
    r = invoke("optimize", BBD_CSV, "--factors", FACTORS, "--target", "ucs_MPa=102.61",
               "--target", "youngs_modulus_GPa=20.78", "--target", "poissons_ratio=0.258",
               "--importance", "ucs_MPa=5", "--importance", "youngs_modulus_GPa=5",
               "--importance", "poissons_ratio=5", "--n-starts", "6", "--json", str(out))
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    best = d["best"]
    assert best["factors"]["bond_strength_MPa"] == pytest.approx(82.07, abs=0.01)
    assert best["factors"]["contact_modulus_GPa"] == pytest.approx(20.0, abs=0.01)
    assert best["predicted"]["ucs_MPa"] == pytest.approx(102.61, abs=0.01)
    assert 0 < best["desirability"] <= 1 and d["solutions"][0] == best


def test_optimize_with_limits_changes_d(tmp_path):
    """Larger-is-better: d = (y - L) / (U - L) at the optimum, with L, U the observed min and
    max of the response by default and the --limits when given; the optimum itself is the
    same point (the largest predicted UCS), only its desirability changes."""
    results = {}
    for name, extra in (("default", []), ("limits", ["--limits", "ucs_MPa=0:300"])):
        out = tmp_path / f"{name}.json"
        r = invoke("optimize", BBD_CSV, "--factors", FACTORS, "--maximize", "ucs_MPa", "--n-starts", "4",
                   *extra, "--json", str(out))
        assert r.exit_code == 0, r.output
        results[name] = json.loads(out.read_text())["best"]
        assert f"D = {results[name]['desirability']:.4f}" in r.output
    ucs = pd.read_csv(BBD_CSV)["ucs_MPa"]
    default, limits = results["default"], results["limits"]
    assert limits["factors"] == pytest.approx(default["factors"], rel=1e-3)
    y = default["predicted"]["ucs_MPa"]
    assert ucs.min() < y <= ucs.max()
    assert default["desirability"] == pytest.approx((y - ucs.min()) / (ucs.max() - ucs.min()), rel=1e-6)
    assert limits["desirability"] == pytest.approx(limits["predicted"]["ucs_MPa"] / 300.0, rel=1e-6)
    assert limits["desirability"] < default["desirability"] - 0.3


def test_range_command(tmp_path):
    out = tmp_path / "range.json"
    r = invoke("range", L25_CSV, "--factors",
               "contact_modulus_GPa,stiffness_ratio,friction_coefficient,bond_tensile_strength_MPa,"
               "bond_cohesion_MPa,bond_friction_angle_deg", "--responses", "cohesion_MPa", "--json", str(out))
    assert r.exit_code == 0, r.output
    d = json.loads(out.read_text())
    assert d["orthogonal"] is True
    assert d["responses"]["cohesion_MPa"]["range"]["bond_cohesion_MPa"] == pytest.approx(9.14, abs=5e-4)


def test_bad_csv_errors_name_file_and_column(tmp_path):
    r = invoke("rsm", BBD_CSV, "--factors", FACTORS, "--responses", "strength")
    assert r.exit_code != 0 and "bbdfo_sandstone_design.csv" in r.output and "'strength'" in r.output
    df = pd.read_csv(BBD_CSV)
    df.loc[4, "ucs_MPa"] = None
    bad = tmp_path / "gap.csv"
    df.to_csv(bad, index=False)
    r = invoke("rsm", str(bad), "--factors", FACTORS, "--responses", "ucs_MPa")
    assert r.exit_code != 0 and "gap.csv" in r.output and "'ucs_MPa'" in r.output and "[5]" in r.output
    r = invoke("optimize", BBD_CSV, "--factors", FACTORS, "--target", "ucs_MPa=500")
    assert r.exit_code != 0 and "outside the limits" in r.output
    r = invoke("optimize", BBD_CSV, "--factors", FACTORS)
    assert r.exit_code != 0 and "at least one goal" in r.output


@pytest.mark.parametrize("args", [["--help"], ["params"], ["calibrate", "--help"], ["run", "--help"], ["rsm", "--help"]])
def test_lookup_commands_import_no_heavy_module(args):
    """Commands that only look things up load none of the numerical libraries (issue 14): the
    statistics modules are imported inside the commands that use them."""
    import subprocess
    import sys
    code = ("import sys\nfrom yadecal.cli.main import main\n"
            f"try:\n    main({args!r})\nexcept SystemExit:\n    pass\n"
            "heavy = ('numpy', 'pandas', 'scipy', 'statsmodels', 'matplotlib', 'pyDOE3', 'pydantic')\n"
            "print('LOADED', sorted(m for m in heavy if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "LOADED []", out
