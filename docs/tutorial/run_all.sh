#!/usr/bin/env bash
# Every command of docs/tutorial.md, in order (run from the repository root).
set -euo pipefail
export YADECAL_STORE=${YADECAL_STORE:-out/tutorial/store}
yadecal=.venv/bin/yadecal
.venv/bin/python workflows/tutorial_data.py --out docs/tutorial
$yadecal calibrate --measurements docs/tutorial/measurements.csv --project docs/tutorial/project.yaml \
    --out out/tutorial/base --quiet
$yadecal compare --measurements docs/tutorial/measurements.csv --calibration out/tutorial/base/calibration.json \
    --out out/tutorial/compare --quiet
$yadecal diagnose --measurements docs/tutorial/measurements.csv --calibration out/tutorial/base/calibration.json \
    --budget 150 --out out/tutorial/diagnose --quiet
$yadecal calibrate --measurements docs/tutorial/measurements.csv --project docs/tutorial/project.yaml \
    --with interaction_range --out out/tutorial/with_range --quiet
$yadecal calibrate --measurements docs/tutorial/measurements.csv --project docs/tutorial/project.yaml \
    --with interaction_range --fit-curves --vtk out/tutorial/vtk --out out/tutorial/with_range_curves --quiet
# the page's figures, from the outputs above
cp out/tutorial/base/figures/curves.png docs/img/tutorial_base_curves.png
cp out/tutorial/diagnose/figures/residuals.png docs/img/tutorial_residuals.png
cp out/tutorial/with_range_curves/figures/curves.png docs/img/tutorial_fit_curves.png
cp out/tutorial/with_range_curves/figures/failed_specimen.png docs/img/tutorial_failed_specimen.png
.venv/bin/python -c "import json; from pathlib import Path; from yadecal.calibration.report import plot_error_history
e = [(n, json.load(open(f'out/tutorial/{d}/calibration.json'))['error']) for n, d in [('base', 'base'), ('with interaction range', 'with_range')]]
plot_error_history(e, Path('docs/img/tutorial_error.png'), tolerance=0.05)"
chromium --headless --no-sandbox --disable-gpu --no-first-run --user-data-dir="$(mktemp -d)" --hide-scrollbars \
    --window-size=1100,1400 --screenshot=docs/img/tutorial_report_first_screen.png "file://$PWD/out/tutorial/base/report.html"
