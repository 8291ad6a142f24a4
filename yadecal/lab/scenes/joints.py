# Smooth-joint marking (JCFpm): which spheres carry which joint normals.
import math

from yade.wrapper import O
from yade.minieigenHP import Vector3

JOINT_REACH = 1.3   # pairs closer than this x (R1 + R2) that straddle a joint are joint contacts


def joint_normal(joint):
    """Unit normal of a joint given as {"normal": [x, y, z]} (scene axes) or {"dip", "dip_direction"}
    (deg; dip measured from the specimen end faces, the x-z plane; load axis y)."""
    if joint.get("normal") is not None:
        nrm = Vector3(*[float(v) for v in joint["normal"]])
        return nrm / nrm.norm()
    dip, ddir = math.radians(joint["dip"]), math.radians(joint.get("dip_direction", 0.0))
    return Vector3(math.sin(dip) * math.cos(ddir), math.cos(dip), math.sin(dip) * math.sin(ddir))


def mark_joints(ctx, joints):
    """Each joint is a plane ({normal or dip/dip_direction, centre (default: the specimen
    centre; old key "position"), radius None}) or a finite disc (radius in m).  JCFpm makes a
    contact a joint contact when its two spheres carry opposite normals of one joint, so both
    spheres of every candidate contact (centre distance below JOINT_REACH x (R1 + R2), at
    least the bonding range: near neighbours that come into contact across the joint while it
    slides must meet it as a joint too) whose segment crosses the plane - inside the disc for
    a finite joint - are marked, each with the normal oriented from the plane towards it, in
    its next free slot jointNormal1..3.  (Marking only the spheres the plane cuts would leave
    bonded contacts across the joint.)  Marked spheres on one side share the normal, so their
    mutual contacts stay ordinary bonds.
    A sphere already carrying a (nearly) parallel normal keeps it (JCFpm could not tell the two
    joints apart: |n1 x n2| < 0.1); one on more than 3 joints keeps the first 3 (counted).
    Returns per-joint counts of marked spheres, candidate joint contacts and the overflows."""
    import numpy as np
    sphere_ids = ctx.sphere_ids
    centre0 = [0.5 * (ctx.box_min[i] + ctx.box_max[i]) for i in range(3)]
    counts, pairs_per_joint, overflow, skipped_parallel = [], [], 0, 0
    reach = max(JOINT_REACH, float(ctx.num["bond_detection_factor"]))
    P = np.array([[O.bodies[i].state.pos[k] for k in range(3)] for i in sphere_ids])
    R = np.array([O.bodies[i].shape.radius for i in sphere_ids])
    ii, jj = [], []
    for k in range(len(sphere_ids)):              # candidate contacts, one row at a time
        dist = np.linalg.norm(P[k + 1:] - P[k], axis=1)
        near = np.nonzero(dist < reach * (R[k] + R[k + 1:]))[0] + k + 1
        ii.extend([k] * len(near))
        jj.extend(near.tolist())
    ii, jj = np.array(ii, dtype=int), np.array(jj, dtype=int)

    def mark(k, side):
        nonlocal overflow, skipped_parallel
        st = O.bodies[sphere_ids[k]].state
        slots = [st.jointNormal1, st.jointNormal2, st.jointNormal3][:int(st.joint)] if st.onJoint else []
        if any(v.cross(side).norm() < 0.1 for v in slots):
            skipped_parallel += int(all(v.dot(side) < 0 for v in slots if v.cross(side).norm() < 0.1))
            return 0
        if len(slots) >= 3:
            overflow += 1
            return 0
        st.onJoint = True
        st.joint = len(slots) + 1
        if st.joint == 1:
            st.jointNormal1 = side
        elif st.joint == 2:
            st.jointNormal2 = side
        else:
            st.jointNormal3 = side
        return 1

    for joint in joints:
        nrm = joint_normal(joint)
        n = np.array([nrm[0], nrm[1], nrm[2]])
        c = np.array([float(v) for v in (joint.get("centre") or joint.get("position") or centre0)])
        radius = joint.get("radius")
        d = (P - c).dot(n)
        cross = np.nonzero(d[ii] * d[jj] < 0)[0] if len(ii) else np.array([], dtype=int)
        if radius is not None and len(cross):
            t = d[ii[cross]] / (d[ii[cross]] - d[jj[cross]])
            x = P[ii[cross]] + (P[jj[cross]] - P[ii[cross]]) * t[:, None]
            cross = cross[np.linalg.norm(x - c, axis=1) <= float(radius)]
        ks = np.unique(np.concatenate([ii[cross], jj[cross]])) if len(cross) else []
        n_marked = 0
        for k in ks:
            n_marked += mark(int(k), nrm if d[k] >= 0 else -nrm)
        counts.append(n_marked)
        pairs_per_joint.append(int(len(cross)))
    return {"spheres_marked_per_joint": counts, "joint_contact_candidates_per_joint": pairs_per_joint,
            "spheres_on_joint": sum(1 for i in sphere_ids if O.bodies[i].state.onJoint),
            "spheres_over_3_joints": overflow, "parallel_markings_skipped": skipped_parallel,
            "candidate_contacts": int(len(ii))}


def mark_run_joints(ctx):
    """Mark the run's joints (jcfpm only) and write joints.json beside the results."""
    if not ctx.run.joints or ctx.model != "jcfpm":
        return None
    import json
    info = mark_joints(ctx, ctx.run.joints)
    info["joints"] = len(ctx.run.joints)
    json.dump(info, open(ctx.out_dir + "/joints.json", "w"), indent=1)
    return info
