"""The Brazilian test's failure load and its jaws (issue 15): the rules on made-up curves and
crack logs, and one small disc between ISRM curved jaws on YADE."""
import pytest

from yadecal.lab.scenes.curves import SPLIT_BINS, SPLIT_SPAN, first_drop_index, through_crack_iteration


def _rows(stresses, broken):
    return [{"axial_stress": s, "broken_bonds_tensile": b, "broken_bonds_shear": 0} for s, b in zip(stresses, broken)]


def test_first_drop_is_the_maximum_before_the_first_major_fall_once_bonds_break():
    # a seating wobble (no bond broken yet) is not a drop; the fall at index 5 is
    rows = _rows([0, 5, 2, 8, 10, 8.5, 12, 3], [0, 0, 0, 1, 6, 10, 12, 40])
    assert first_drop_index(rows, 0.10, n_bonds=100) == 4
    assert first_drop_index(rows, 0.20, n_bonds=100) == 6     # 8.5 is only 15 % below 10
    assert first_drop_index(rows[:7], 0.5, n_bonds=100) == 6  # never falls: the maximum


def test_a_through_crack_needs_every_bin_of_the_loaded_diameter():
    d, centre = 1.0, (0.5, 0.5)
    width = SPLIT_SPAN * d / SPLIT_BINS
    ys = [centre[1] - 0.5 * SPLIT_SPAN * d + (k + 0.5) * width for k in range(SPLIT_BINS)]
    line = [(100 + k, 0.5 + 0.01 * (-1) ** k, y, "tensile") for k, y in enumerate(ys)]
    assert through_crack_iteration(line, centre, d) == 100 + SPLIT_BINS - 1
    # shear cracks, or cracks off the loaded diameter, do not complete it
    assert through_crack_iteration(line[:-1] + [(999, 0.5, ys[-1], "shear")], centre, d) is None
    assert through_crack_iteration(line[:-1] + [(999, 0.8, ys[-1], "tensile")], centre, d) is None
    # order by iteration, not by list position
    assert through_crack_iteration(list(reversed(line)), centre, d) == 100 + SPLIT_BINS - 1
