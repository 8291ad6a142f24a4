"""Curve analysis shared by the YADE scene (scenes/lab.py) and the reference DEM
(yadecal.refdem): one copy of each rule, plain Python (no yade, no numpy), so that YADE's
Python imports it from beside the scene and yadecal imports it as
``yadecal.lab.scenes.curves``.

Rows are dicts of one curve point each (axial_strain, axial_stress, deviatoric_stress,
lateral_strain, ...), SI units, compression positive.
"""
import math

# Post-peak stop: the stress has fallen below stop_fraction x peak AND the specimen has really
# started to fail (not the seating of the platens): at least this many bonds broken ...
MIN_BROKEN_BONDS = 5
# ... and at least this fraction of the initial bonds.
MIN_BROKEN_FRACTION = 0.01


def failed_enough(n_broken, n_bonds):
    """The post-peak stop may fire only once this many bonds are broken."""
    return n_broken >= max(MIN_BROKEN_BONDS, MIN_BROKEN_FRACTION * n_bonds)


class Peak:
    """Running peak of a curve and the post-peak stop rule.

    ``floor``: the peak before any point (-inf for compression; 0 for tension, where a
    curve that never pulls reports a zero strength)."""

    def __init__(self, floor=-math.inf):
        self.value = floor
        self.index = 0

    def update(self, value, index):
        if value > self.value:
            self.value, self.index = value, index

    def should_stop(self, value, stop_fraction, n_broken, n_bonds):
        return self.value > 0 and value < stop_fraction * self.value and failed_enough(n_broken, n_bonds)


def slope(xs, ys):
    """Least-squares slope of ys against xs (nan for fewer than 2 points or no spread)."""
    n = len(xs)
    if n < 2:
        return float("nan")
    mx, my = sum(xs) / n, sum(ys) / n
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


ELASTIC_WINDOW = (0.4, 0.6)     # fraction of the reference deviatoric stress: the tangent modulus window
# E and nu are constants of the intact specimen: they are read on the part of the curve before
# this fraction of the initial bonds has broken.  A specimen that breaks progressively (bonds
# across gaps, interlocking clumps) can lose a third of its bonds before its peak; fitted there,
# the lateral strain of the damage reads as a Poisson's ratio of 0.6-3 (docs/diagnosis.md).
ELASTIC_DAMAGE_LIMIT = 0.05
# The compressive strength is the peak before the first major failure: a load drop of this
# fraction from a maximum of at least FAILURE_FLOOR x the curve's largest stress, once bonds
# really break during the test (``failed_enough``).  What a specimen carries after that, when its fragments jam
# between the platens and the load rises again, is not its strength.
FAILURE_DROP = 0.10
FAILURE_FLOOR = 0.2


def broken(row):
    """Bonds broken so far at a curve point (tensile + shear)."""
    return row.get("broken_bonds_tensile", 0) + row.get("broken_bonds_shear", 0)


def intact_part(rows, n_bonds):
    """The leading rows before ELASTIC_DAMAGE_LIMIT x n_bonds bonds have broken since the first
    row (bonds broken while a triaxial cell was confined do not count); all rows when n_bonds
    is unknown."""
    if not n_bonds or not rows:
        return rows
    start = broken(rows[0])
    for k, r in enumerate(rows):
        if broken(r) - start >= ELASTIC_DAMAGE_LIMIT * n_bonds:
            return rows[:k]
    return rows


def elastic_properties(rows, ipk, n_bonds=None):
    """(tangent Young's modulus, secant modulus, Poisson's ratio) from the pre-peak part of a
    compression curve (rows[0..ipk], deviatoric stress q), ISRM-style: the tangent and nu fitted
    in the ELASTIC_WINDOW of a reference stress (the middle 4 points if it holds fewer than 3),
    the secant q / strain at the point nearest to half of it.  The reference stress is the peak
    q; when ELASTIC_DAMAGE_LIMIT of the ``n_bonds`` bonds have broken before the top of that
    window, it is the largest q carried before they had (:func:`intact_part`)."""
    pre = rows[:ipk + 1]
    lo, hi = ELASTIC_WINDOW

    def window_of(part, qref):
        return [k for k, r in enumerate(part) if lo * qref <= r["deviatoric_stress"] <= hi * qref]

    qref = pre[-1]["deviatoric_stress"]
    window = window_of(pre, qref)
    intact = intact_part(pre, n_bonds)
    if len(intact) >= 3 and window and window[-1] >= len(intact):        # damage inside the window
        pre = intact
        qref = max(r["deviatoric_stress"] for r in pre)
        window = window_of(pre, qref)
    window = [pre[k] for k in window]
    if len(window) < 3:
        window = pre[max(0, len(pre) // 2 - 2): len(pre) // 2 + 2]
    e_tan = slope([r["axial_strain"] for r in window], [r["deviatoric_stress"] for r in window])
    nu = -slope([r["axial_strain"] for r in window], [r["lateral_strain"] for r in window])
    half = min(pre, key=lambda r: abs(r["deviatoric_stress"] - 0.5 * qref))
    e_sec = half["deviatoric_stress"] / half["axial_strain"] if half["axial_strain"] > 0 else float("nan")
    return e_tan, e_sec, nu


def failure_index(rows, n_bonds):
    """Index of the compressive strength on a compression curve: the peak deviatoric stress
    before the first major failure (FAILURE_DROP, FAILURE_FLOOR), the curve's largest if it
    never fails so."""
    return first_drop_index(rows, FAILURE_DROP, n_bonds, key="deviatoric_stress", floor=FAILURE_FLOOR)


def compression_properties(rows, n_bonds):
    """What a compression test (UCS, triaxial) reports from its curve: the strength at the
    first major failure (:func:`failure_index`) and the elastic constants of the intact
    specimen (:func:`elastic_properties`).  SI units."""
    ipk = failure_index(rows, n_bonds)
    e_tan, e_sec, nu = elastic_properties(rows, ipk, n_bonds)
    return {"peak_stress": rows[ipk]["axial_stress"], "deviatoric_peak": rows[ipk]["deviatoric_stress"],
            "youngs_modulus": e_tan, "youngs_modulus_secant": e_sec, "poissons_ratio": nu,
            "strain_at_peak": rows[ipk]["axial_strain"], "confining_pressure": rows[ipk]["lateral_stress"]}


def tension_modulus(rows, ipk, peak):
    """Young's modulus in tension: slope of the pre-peak points below 60 % of the peak.  With
    only one such point (a weak specimen that peaks within a few samples), its secant from
    the unloaded start (the glued specimen starts at zero strain and zero load)."""
    sel = [r for r in rows[:ipk + 1] if r["axial_stress"] < 0.6 * peak]
    if len(sel) == 1 and sel[0]["axial_strain"] > 0:
        return sel[0]["axial_stress"] / sel[0]["axial_strain"]
    return slope([r["axial_strain"] for r in sel], [r["axial_stress"] for r in sel])


def uniaxial_strain_moduli(rows):
    """Elastic constants of a uniaxial-strain (oedometric) curve, from its second half (past
    the seating of the walls): M = lambda + 2G (axial), lambda (lateral stress)."""
    late = rows[len(rows) // 2:]
    xs = [r["axial_strain"] for r in late]
    m = slope(xs, [r["axial_stress"] for r in late])
    lam = slope(xs, [r["lateral_stress"] for r in late])
    g = 0.5 * (m - lam)
    return {"constrained_modulus": m, "youngs_modulus": g * (3 * lam + 2 * g) / (lam + g),
            "poissons_ratio": lam / (2 * (lam + g)), "lame_lambda": lam, "shear_modulus": g}


def cross_section_area(spec):
    """Initial cross-section normal to the load axis (y) from the specimen box:
    pi D^2 / 4 for a cylinder, width x depth otherwise."""
    box_min, box_max = spec["box_min"], spec["box_max"]
    dims = [box_max[k] - box_min[k] for k in range(3)]
    if spec.get("shape", "prism") == "cylinder":
        return math.pi * (0.5 * dims[0]) ** 2
    return dims[0] * dims[2]


class StrainGauge:
    """Homogeneous normal strain of the middle half of the specimen (along the load axis),
    fitted by least squares to the particle displacements: a strain gauge that does not need
    walls in contact (the lateral walls of a UCS test stand off the specimen).

    ``points``: reference positions [(x, y, z), ...] of all spheres; ``select`` gives the
    indices used; ``strain(k, coords)`` takes the current k coordinates of those spheres."""

    def __init__(self, points, box_min, box_max, axis=1):
        h = box_max[axis] - box_min[axis]
        y0, y1 = box_min[axis] + 0.25 * h, box_max[axis] - 0.25 * h
        self.select = [n for n, p in enumerate(points) if y0 < p[axis] < y1]
        self.ref = [tuple(points[n]) for n in self.select]
        self.mean = [sum(p[k] for p in self.ref) / len(self.ref) for k in range(3)]

    def strain(self, k, coords):
        """Compression-positive normal strain along axis k."""
        num = den = 0.0
        mk = self.mean[k]
        for p, c in zip(self.ref, coords):
            x = p[k] - mk
            num += (c - p[k]) * x
            den += x * x
        return -num / den


# The Brazilian test's failure load (ISRM 1978; ASTM D3967): T = 2 P / (pi D t), P the load at
# which the disc fails, and the test counts only if it failed at its centre, where the tensile
# stress is uniform, not under a loading jaw.  A brittle rock splits at once from there and the
# load drops; a bonded-sphere disc starts cracking at its centre at about the direct tensile
# strength and can then carry several times that load, crushed between the jaws
# (workflows/disc_resolution.py, docs/diagnosis.md).  So the lab reads P when the disc has
# failed at its centre: when the tensile bonds broken within CENTRE_ZONE x D of the centre reach
# ZONE_FAILURE of the bonds there.  The test is valid if that happens before either loading
# zone (within CENTRE_ZONE x D of a jaw's contact point) has lost ZONE_FAILURE of its bonds,
# in any mode.  A disc that never fails at its centre reports its peak, marked invalid.
CENTRE_ZONE = 0.2
ZONE_FAILURE = 0.01


def zone_of(x, y, centre, diameter):
    """'centre', 'jaw' (near either loading point on the y axis) or None."""
    r = CENTRE_ZONE * diameter
    dx, dy = x - centre[0], y - centre[1]
    if dx * dx + dy * dy < r * r:
        return "centre"
    if dx * dx + (abs(dy) - 0.5 * diameter) ** 2 < r * r:
        return "jaw"
    return None


def brazilian_failure(cracks, zone_bonds, centre, diameter):
    """(iteration at which the disc failed at its centre or None, valid).  ``cracks``:
    (iteration, x, y, mode); ``zone_bonds``: {"centre": bonds initially in the central zone,
    "jaw": in the two loading zones together}."""
    need = {z: max(1, math.ceil(ZONE_FAILURE * n)) for z, n in zone_bonds.items()}
    need["jaw"] = max(1, math.ceil(ZONE_FAILURE * zone_bonds["jaw"] / 2))     # either jaw
    count = {"centre": 0, "jaw_lo": 0, "jaw_hi": 0}
    jaw_failed = False
    for it, x, y, mode in sorted(cracks, key=lambda c: c[0]):
        zone = zone_of(x, y, centre, diameter)
        if zone == "centre" and mode == "tensile":
            count["centre"] += 1
            if count["centre"] >= need["centre"]:
                return it, not jaw_failed
        elif zone == "jaw":
            side = "jaw_lo" if y < centre[1] else "jaw_hi"
            count[side] += 1
            jaw_failed = jaw_failed or count[side] >= need["jaw"]
    return None, False


# A second reading, measured beside it (workflows/disc_resolution.py), not what the lab reports:
# the split is "through-going" when tensile cracks within SPLIT_BAND x D of the loaded diameter
# fill each of SPLIT_BINS equal bins of its central SPLIT_SPAN x D (|y - centre| < SPLIT_SPAN D / 2).
SPLIT_BAND = 0.1
SPLIT_SPAN = 0.8
SPLIT_BINS = 8


def through_crack_iteration(cracks, centre, diameter):
    """Iteration of the tensile crack that completes a through-going split along the loaded
    diameter (the y axis through ``centre`` = (x, y)), or None.  ``cracks``: (iteration, x, y,
    mode) in any order."""
    bins, half = set(), 0.5 * SPLIT_SPAN * diameter
    width = SPLIT_SPAN * diameter / SPLIT_BINS
    for it, x, y, mode in sorted(cracks, key=lambda c: c[0]):
        if mode != "tensile" or abs(x - centre[0]) > SPLIT_BAND * diameter or abs(y - centre[1]) >= half:
            continue
        bins.add(int((y - centre[1] + half) // width))
        if len(bins) == SPLIT_BINS:
            return it
    return None


def first_drop_index(rows, drop_fraction, n_bonds, key="axial_stress", floor=0.0):
    """Index of the running maximum of ``key`` before the curve first falls below
    (1 - drop_fraction) x that maximum once bonds have really started to break
    since the first row (``failed_enough``: not the seating of the platens, nor bonds broken
    while a triaxial cell was confined), from a maximum of at least ``floor``
    x the whole curve's maximum: the first major load drop.  The whole curve's maximum if it
    never falls that far."""
    top, start = max(r[key] for r in rows), broken(rows[0])
    best = 0
    for k, r in enumerate(rows):
        v = r[key]
        if v > rows[best][key]:
            best = k
        elif v < (1.0 - drop_fraction) * rows[best][key] and rows[best][key] >= floor * top and \
                failed_enough(broken(r) - start, n_bonds):
            return best
    return best
