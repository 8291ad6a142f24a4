"""The diagnosis figures are drawn on matplotlib Figures (no backend switch, no pyplot)."""
def test_residual_plot_draws_without_pyplot(tmp_path):
    """The diagnosis's residual figure is drawn on a matplotlib Figure (no backend switch):
    a real PNG comes out and pyplot is never imported by it."""
    import sys

    from yadecal.calibration.measurements import load_measurements
    from yadecal.diagnosis.compare import compare, plot_residuals
    p = tmp_path / "m.csv"
    p.write_text("test,confining_pressure_MPa,property,value,unit,std\n"
                 "ucs,0,peak_stress,100,MPa,2\ntriaxial_compression,10,peak_stress,180,MPa,4\n")
    m = load_measurements(p)
    base = compare(m, {r.key: 0.8 * r.value for r in m}, {})
    fixed = compare(m, {r.key: 1.01 * r.value for r in m}, {})
    had_pyplot = "matplotlib.pyplot" in sys.modules
    out = plot_residuals({"base": base, "+effect": fixed}, tmp_path / "res.png", "twin")
    assert (tmp_path / "res.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.endswith("res.png")
    assert had_pyplot or "matplotlib.pyplot" not in sys.modules
