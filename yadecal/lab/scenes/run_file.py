# The run file a scene is started with (written by yadecal.lab.laboratory): data only, and
# complete - every material, condition and numerical value the scene reads is in it, so the
# scene has no defaults of its own that could drift from yadecal/lab/parameters.py.
#   model       "cohfrict" | "jcfpm"
#   material    micro-parameters in SI units (yadecal/lab/parameters.py: meaning and ranges)
#   test        ucs | triaxial_compression | triaxial_extension | uniaxial_strain |
#               direct_tension | brazilian | direct_shear
#   conditions  confining_pressure (Pa), strain_rate (1/s), stop_fraction, max_strain, ...
#   specimen    path of a specimen JSON (spheres [x, y, z, r], box_min, box_max, shape)
#   numerics    timestep_safety, damping, record_every, seed (for the random choices here)
#   joint       list of joints (jcfpm) or null
#   out_dir     where result.json, curve.csv and cracks.csv go
import json


class MissingValue(KeyError):
    def __str__(self):
        return self.args[0]


class Section(dict):
    """One section of the run file; a missing value names itself."""

    def __init__(self, name, values):
        super().__init__(values or {})
        self.name = name

    def __missing__(self, key):
        raise MissingValue("the run file has no %s.%s (yadecal writes every value the scene reads)"
                           % (self.name, key))


class Run:
    def __init__(self, path):
        data = json.load(open(path))
        self.model = data["model"]
        self.test = data["test"]
        self.material = Section("material", data["material"])
        self.conditions = Section("conditions", data["conditions"])
        self.numerics = Section("numerics", data["numerics"])
        self.out_dir = data["out_dir"]
        self.specimen = json.load(open(data["specimen"]))
        joints = data.get("joint") or []
        self.joints = [joints] if isinstance(joints, dict) else list(joints)
        self.extras = data     # the whole file, for per-run features that add their own keys
