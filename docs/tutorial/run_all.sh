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
    --confirm 1 --confirm-by screened_optimum --budget 150 --out out/tutorial/diagnose --quiet
$yadecal calibrate --measurements docs/tutorial/measurements.csv --project docs/tutorial/project.yaml \
    --with rolling_resistance --out out/tutorial/with_rolling --quiet
$yadecal calibrate --measurements docs/tutorial/measurements.csv --project docs/tutorial/project.yaml \
    --with rolling_resistance --fit-curves --vtk out/tutorial/vtk --out out/tutorial/with_rolling_curves --quiet
