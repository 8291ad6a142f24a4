# Direct shear of a joint (JCFpm) at constant normal stress.
import math

from yade.wrapper import O
from yade.minieigenHP import Vector3

from curves import slope

AXIS = 1


class NormalServo:
    """Velocity servo on the normal stress with a secant estimate of the normal stiffness
    (Pa per m of closure): each update asks for half the closure still missing.  Once frozen
    (after seating) the stiffness is kept and an integral part follows dilation without a lag."""

    def __init__(self, ref_body, sigma_n, v_max, chunk):
        self.ref, self.sigma_n, self.v_max, self.chunk = ref_body, sigma_n, v_max, chunk
        self.k = None
        self.last = None
        self.frozen = False
        self.v_int = 0.0

    def vy(self, sn):
        sigma_n, v_max = self.sigma_n, self.v_max
        y = self.ref.state.pos[AXIS]
        if self.last is not None and not self.frozen:
            dy, ds = y - self.last[0], sn - self.last[1]
            if abs(dy) > 1e-12 and -ds / dy > 0 and sn > 0.05 * sigma_n:
                k = -ds / dy
                self.k = k if self.k is None else 0.5 * (self.k + k)
        self.last = (y, sn)
        if self.k is None:
            return -v_max if sn < sigma_n else 0.0
        v = -0.5 * (sigma_n - sn) / self.k / (self.chunk * O.dt)
        if self.frozen:
            self.v_int = max(-v_max, min(v_max, self.v_int + 0.2 * v))
            v += self.v_int
        return max(-v_max, min(v_max, v))


def in_chunks(ctx, chunk, before, after, name):
    """before(); then repeatedly `chunk` steps and after(iteration), which returns whether to
    go on; before() again ahead of every further chunk (a servo update between chunks)."""
    before()

    def tick(it, t):
        if not after(it):
            return True
        before()
        return False
    ctx.loop.run(tick, chunk, name)


def direct_shear_test(ctx):
    """Shear box on a prism with a joint (give one, e.g. joint_dip = 0: the plane y = mid):
    the spheres more than clamp_thickness_radii mean radii below / above the mid plane form
    rigid lower / upper blocks; the lower one is held, the upper one first seated at the
    normal stress (confining_pressure) and then driven along x at shear_velocity while a
    servo on its y velocity holds the normal stress (constant normal load).  Before shearing
    the servo holds the normal stress until it has settled (within 1 % for 10 updates); the
    shear velocity then rises linearly from 0 over the first 10 % of max_shear_displacement
    (the travel during the ramp counts as shear displacement) so that no start-up
    kick (inertia, a normal-stress overshoot) is taken for a peak.
    Shear stress = -(x force on the upper block) / plan area; normal displacement
    (dilation positive) = upward travel of the upper block since shearing began."""
    cond, num = ctx.cond, ctx.num
    sigma_n = float(cond["confining_pressure"])
    shear_rate = float(cond["shear_velocity"])           # m/s
    max_disp = float(cond["max_shear_displacement"])
    ramp = 0.1 * max_disp      # the shear velocity is ramped up over the first 10 % of travel
    sn_tol = 0.01              # settled: normal stress within 1 % for 10 servo updates
    thick = float(num["clamp_thickness_radii"]) * ctx.r_mean
    ymid = 0.5 * (ctx.box_min[AXIS] + ctx.box_max[AXIS])
    ids = ctx.sphere_ids
    lower = [i for i in ids if O.bodies[i].state.pos[AXIS] < ymid - thick]
    upper = [i for i in ids if O.bodies[i].state.pos[AXIS] > ymid + thick]
    for i in lower + upper:
        O.bodies[i].state.blockedDOFs = "xyzXYZ"
        O.bodies[i].state.vel = Vector3(0, 0, 0)
    area = ctx.dims[0] * ctx.dims[2]
    every = int(num["record_every"])
    chunk = max(1, min(every, 20))          # servo update interval, steps
    ref = O.bodies[upper[0]]
    servo = NormalServo(ref, sigma_n, shear_rate, chunk)
    st = {"sn": 0.0, "fx": 0.0, "ok": 0, "n": 0}

    def measure():
        st["fx"] = sum(O.forces.f(i)[0] for i in upper)
        st["sn"] = sum(O.forces.f(i)[AXIS] for i in upper) / area   # compression pushes the block up

    def drive(vx, vy):
        for i in upper:
            O.bodies[i].state.vel = Vector3(vx, vy, 0)

    def hold():
        drive(0.0, servo.vy(st["sn"]))

    # 1. seating: close the joint until the normal stress is held within 2 % for 5 updates
    def seated(it):
        measure()
        st["ok"] = st["ok"] + 1 if abs(st["sn"] - sigma_n) < 0.02 * sigma_n else 0
        st["n"] += 1
        return st["ok"] < 5 and it < 2_000_000
    in_chunks(ctx, chunk, hold, seated, "seating")
    if st["ok"] < 5:
        raise RuntimeError("direct shear: normal stress %.3g Pa not reached while seating" % sigma_n)
    n_seat = st["n"]
    servo.frozen = True        # shear changes the normal stress too: keep the seating stiffness

    # 1b. settling: hold the normal stress (servo with its integral part) until it is steady
    st["ok"], st["n"] = 0, 0

    def settled(it):
        measure()
        st["ok"] = st["ok"] + 1 if abs(st["sn"] - sigma_n) < sn_tol * sigma_n else 0
        st["n"] += 1
        return (st["ok"] < 10 or st["n"] < 20) and st["n"] < 1000
    in_chunks(ctx, chunk, hold, settled, "settling")
    n_settle = st["n"]
    y0 = ref.state.pos[AXIS]
    joint_ctc = [i for i in O.interactions if i.isReal and getattr(i.phys, "isOnJoint", False)]
    n_joint = len(joint_ctc)
    joint_area = sum(i.phys.crossSection for i in joint_ctc)

    # 2. shearing at constant normal stress, velocity ramped up over `ramp`
    rows, cracks, record = ctx.results.rows, ctx.cracks, ctx.results.record
    sh = {"ux": 0.0, "peak": 0.0, "ipk": 0, "k": 0, "n": 0, "vx": 0.0}
    ramp_steps = 2.0 * ramp / (shear_rate * O.dt)   # linear ramp: travel `ramp` while accelerating
    max_steps = O.iter + int((max_disp + ramp) / (shear_rate * O.dt)) + 10 * every

    def push():
        n = sh["n"]
        sh["vx"] = shear_rate * min(1.0, (n + 0.5 * chunk) / ramp_steps) if ramp_steps > 0 else shear_rate
        drive(sh["vx"], servo.vy(st["sn"]))

    def sheared(it):
        sh["n"] += chunk
        sh["ux"] += sh["vx"] * chunk * O.dt
        measure()
        sh["k"] += chunk
        if sh["k"] >= every:
            sh["k"] = 0
            cracks.update(it, len(rows))
            tau = -st["fx"] / area
            record(shear_displacement=sh["ux"], shear_stress=tau, normal_stress=st["sn"],
                   normal_displacement=ref.state.pos[AXIS] - y0)
            if tau > sh["peak"]:
                sh["peak"], sh["ipk"] = tau, len(rows) - 1
        return sh["ux"] < max_disp and it < max_steps
    in_chunks(ctx, chunk, push, sheared, "loading")

    if len(rows) < 5:
        raise RuntimeError("direct shear: too few curve points (raise max_shear_displacement)")
    peak, ipk = sh["peak"], sh["ipk"]
    tail = rows[int(0.8 * len(rows)):]
    late = rows[len(rows) // 2:]
    dil = slope([r["shear_displacement"] for r in late], [r["normal_displacement"] for r in late])
    sn_mean = sum(r["normal_stress"] for r in rows) / len(rows)
    return {"peak_shear_stress": peak,
            "residual_shear_stress": sum(r["shear_stress"] for r in tail) / len(tail),
            "normal_stress": sigma_n, "normal_stress_mean": sn_mean,
            "normal_stress_error_max": max(abs(r["normal_stress"] - sigma_n) for r in rows) / sigma_n,
            "shear_displacement_at_peak": rows[ipk]["shear_displacement"],
            "normal_stress_at_peak": rows[ipk]["normal_stress"],
            "peak_friction_angle": math.degrees(math.atan2(peak, sigma_n)),
            "dilation_angle_measured": math.degrees(math.atan(dil)),
            "normal_displacement_final": rows[-1]["normal_displacement"],
            "normal_stiffness_estimate": servo.k,
            "joint_contacts": n_joint, "joint_contact_area": joint_area,
            "joint_contacts_final": sum(1 for i in O.interactions if i.isReal and getattr(i.phys, "isOnJoint", False)),
            "shear_ramp_displacement": ramp, "seating_updates": n_seat, "settling_updates": n_settle,
            "upper_block_spheres": len(upper), "lower_block_spheres": len(lower)}
