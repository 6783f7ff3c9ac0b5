#!/usr/bin/env python3
"""Muscle-wrapping cases from OpenSim's own numbers, without OpenSim (issue 22).

For every model JSON in tests/osim_reference (written by scripts/osim_reference.py with
OpenSim 4.6) and every (state, muscle) whose path has wrap objects, this writes one case to
tests/osim_reference/wrap_cases.json:

- `points`: the path's fixed points in ground, the active ones only (OpenSim's current
  path without the wrap points `pwpt1`, `pwpt2`);
- `wraps`: the path's wrap objects in PathWrapSet order, each with its shape and geometry
  (the .osim's WrapSphere radius, WrapCylinder radius and length, WrapEllipsoid
  dimensions), its quadrant and `active` flag, its pose in ground (`origin`, and `rotation`
  whose columns are the wrap frame's axes in ground) and the PathWrap's `method` and
  `range`, the range converted to indices into `points` the way OpenSim's
  GeometryPath::applyWrapObjects does (first active point at or after `range[0]`, last at
  or before `range[1]`; 1-based, -1 or absent for the first/last point);
- `opensim`: OpenSim's total length and current path as a `sequence` (an integer is a
  fixed point, `"w<k>"` the two tangent points of wrap k) with the tangent points
  `tangent[k] = [r1, r2]` in ground.

OpenSim's current path names every tangent point `pwpt1`/`pwpt2`, not the wrap that made it;
each pair is assigned to the path's wrap object whose surface both points lie on (the
largest surface residual of the assignments is printed and stored in `checks`).

The wrap frame's pose in its body is OpenSim's WrapObject `_pose`: rotation
`setRotationToBodyFixedXYZ(xyz_body_rotation)` (R = Rx(a) Ry(b) Rz(c)) and `translation`.

Plain Python 3 and the standard library only. Deterministic: the same inputs give a
byte-identical file. Every case is kept (no subsampling needed: about 1 MB).

    python3 scripts/osim_wrap_cases.py --models-dir /work/shared/models/osim \
        --ref tests/osim_reference --out tests/osim_reference/wrap_cases.json
"""

import argparse
import json
import math
import os
import xml.etree.ElementTree as ET

MODELS = [
    "arm26",
    "leg6dof9musc",
    "gait10dof18musc",
    "squatToStand_3dof9musc",
    "LaiUhlrich2022_scaled",
    "das3",
]
WRAP_CLASSES = ("WrapSphere", "WrapCylinder", "WrapEllipsoid")


def vec(text):
    return [float(x) for x in text.split()]


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def body_fixed_xyz(angles):
    """SimTK's Rotation::setRotationToBodyFixedXYZ: Rx(a) Ry(b) Rz(c)."""
    a, b, c = angles
    ca, sa, cb, sb, cc, sc = (math.cos(a), math.sin(a), math.cos(b), math.sin(b),
                              math.cos(c), math.sin(c))
    rx = [[1, 0, 0], [0, ca, -sa], [0, sa, ca]]
    ry = [[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]]
    rz = [[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]]
    return matmul(matmul(rx, ry), rz)


def child_text(elem, tag, default=None):
    c = elem.find(tag)
    return c.text.strip() if c is not None and c.text is not None else default


def strip_defaults(root):
    """The model element without its <defaults> (templates, not model content)."""
    model = root.find("Model")
    for d in model.findall("defaults"):
        model.remove(d)
    return model


def wrap_objects(model):
    """name -> wrap object (shape, geometry, quadrant, active, body, local pose)."""
    out = {}
    for owner in model.iter():
        wos = owner.find("WrapObjectSet")
        if wos is None or "name" not in owner.attrib:
            continue
        body = owner.attrib["name"]
        objects = wos.find("objects")
        for w in list(objects) if objects is not None else []:
            if w.tag not in WRAP_CLASSES:
                raise SystemExit(f"unsupported wrap object class {w.tag}")
            o = {
                "name": w.attrib["name"],
                "shape": w.tag[4:].lower(),
                "body": body,
                "active": child_text(w, "active", "true").lower() == "true",
                "quadrant": child_text(w, "quadrant", "all"),
                "xyz_body_rotation": vec(child_text(w, "xyz_body_rotation", "0 0 0")),
                "translation": vec(child_text(w, "translation", "0 0 0")),
            }
            if w.tag == "WrapSphere":
                o["radius"] = float(child_text(w, "radius", "1"))
            elif w.tag == "WrapCylinder":
                o["radius"] = float(child_text(w, "radius", "1"))
                o["length"] = float(child_text(w, "length", "1"))
            else:
                o["dimensions"] = vec(child_text(w, "dimensions", "1 1 1"))
            out[o["name"]] = o
    return out


def muscle_paths(model):
    """muscle name -> (PathPointSet names, [(wrap object, method, range)])."""
    out = {}
    force_set = model.find("ForceSet")
    for m in force_set.find("objects"):
        gp = m.find("GeometryPath")
        if gp is None:
            continue
        pps = gp.find("PathPointSet/objects")
        names = [p.attrib["name"] for p in pps] if pps is not None else []
        wraps = []
        pws = gp.find("PathWrapSet/objects")
        for pw in list(pws) if pws is not None else []:
            rng = child_text(pw, "range")
            rng = [int(x) for x in rng.split()] if rng else [-1, -1]
            wraps.append((child_text(pw, "wrap_object"), child_text(pw, "method", "hybrid"), rng))
        out[m.attrib["name"]] = (names, wraps)
    return out


def pose_in_ground(obj, bodies):
    """The wrap frame's origin and rotation (columns = its axes) in ground."""
    if obj["body"] == "ground":
        o, r = [0.0, 0.0, 0.0], [[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]]
    else:
        b = bodies[obj["body"]]
        o, r = b["origin"], b["R"]
    local = body_fixed_xyz(obj["xyz_body_rotation"])
    t = obj["translation"]
    origin = [o[i] + sum(r[i][k] * t[k] for k in range(3)) for i in range(3)]
    return origin, matmul(r, local)


def surface_residual(obj, origin, rot, x):
    """Distance-like residual of a ground point from the wrap object's surface (m)."""
    d = [x[i] - origin[i] for i in range(3)]
    loc = [sum(rot[k][i] * d[k] for k in range(3)) for i in range(3)]  # rotᵀ d
    if obj["shape"] == "sphere":
        return abs(math.sqrt(sum(v * v for v in loc)) - obj["radius"])
    if obj["shape"] == "cylinder":
        return abs(math.hypot(loc[0], loc[1]) - obj["radius"])
    a = obj["dimensions"]
    f = math.sqrt(sum((loc[i] / a[i]) ** 2 for i in range(3)))
    return abs(f - 1.0) * min(a)


def active_range(rng, all_names, active_names):
    """OpenSim's wrap range as indices into the active fixed points, or None."""
    n = len(all_names)
    start = 0 if rng[0] < 1 else rng[0] - 1
    end = n - 1 if rng[1] < 1 else rng[1] - 1
    fwd = next((j for j in range(start, end + 1) if all_names[j] in active_names), None)
    rev = next((j for j in range(end, start - 1, -1) if all_names[j] in active_names), None)
    if fwd is None or rev is None:
        return None
    return [active_names.index(all_names[fwd]), active_names.index(all_names[rev])]


def split_path(names, xyz):
    """OpenSim's current path -> (fixed names, fixed xyz, [(position, r1, r2)])."""
    fixed_names, fixed, pairs, seq = [], [], [], []
    i = 0
    while i < len(names):
        if names[i] == "pwpt1":
            assert names[i + 1] == "pwpt2", names
            pairs.append((len(seq), xyz[i], xyz[i + 1]))
            seq.append(None)
            i += 2
        else:
            assert not names[i].startswith("pwpt"), names
            seq.append(len(fixed))
            fixed_names.append(names[i])
            fixed.append(xyz[i])
            i += 1
    return fixed_names, fixed, pairs, seq


def model_cases(stem, models_dir, ref_dir, worst):
    ref = json.load(open(os.path.join(ref_dir, stem + ".json")))
    model = strip_defaults(ET.parse(os.path.join(models_dir, stem + ".osim")).getroot())
    objects = wrap_objects(model)
    paths = muscle_paths(model)
    muscle_names = [m["name"] for m in ref["muscles"]]
    cases = []
    for si, st in enumerate(ref["states"]):
        for mi, mname in enumerate(muscle_names):
            all_names, pws = paths[mname]
            if not pws:
                continue
            cur = st["path_points_in_ground"][mname]
            fixed_names, fixed, pairs, seq = split_path(cur["points"], cur["xyz"])
            wraps = []
            for wname, method, rng in pws:
                obj = objects[wname]
                origin, rot = pose_in_ground(obj, st["body_origin_in_ground_and_R"])
                w = {"name": wname, "shape": obj["shape"], "active": obj["active"],
                     "quadrant": obj["quadrant"], "method": method, "range": rng,
                     "range_in_points": active_range(rng, all_names, fixed_names),
                     "origin": origin, "rotation": rot}
                for k in ("radius", "length", "dimensions"):
                    if k in obj:
                        w[k] = obj[k]
                wraps.append(w)
            tangent = {}
            for pos, r1, r2 in pairs:
                res = [max(surface_residual(objects[w["name"]], w["origin"], w["rotation"], r)
                           for r in (r1, r2)) for w in wraps]
                k = min(range(len(wraps)), key=lambda j: res[j])
                assert str(k) not in tangent, (stem, si, mname)
                worst[stem] = max(worst.get(stem, 0.0), res[k])
                tangent[str(k)] = [r1, r2]
                seq[pos] = "w%d" % k
            cases.append({"model": stem, "state": si, "muscle": mname, "points": fixed,
                          "wraps": wraps,
                          "opensim": {"length": st["muscle_length"][mi], "sequence": seq,
                                      "tangent": tangent}})
    return cases


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models-dir", default="/work/shared/models/osim")
    ap.add_argument("--ref", default="tests/osim_reference")
    ap.add_argument("--out", default="tests/osim_reference/wrap_cases.json")
    args = ap.parse_args()
    cases, worst = [], {}
    for stem in MODELS:
        c = model_cases(stem, args.models_dir, args.ref, worst)
        print(f"{stem}: {len(c)} cases, "
              f"{sum(len(x['opensim']['tangent']) for x in c)} active wraps, "
              f"worst tangent-point surface residual {worst.get(stem, 0.0):.2e} m")
        cases += c
    doc = {
        "source": "scripts/osim_wrap_cases.py from tests/osim_reference/*.json (OpenSim 4.6) "
                  "and shared/models/osim/*.osim",
        "units": "m; rotation columns are the wrap frame's axes in ground",
        "checks": {"tangent_point_surface_residual_max": worst},
        "cases": cases,
    }
    with open(args.out, "w") as f:
        json.dump(doc, f, separators=(",", ":"), sort_keys=True)
        f.write("\n")
    print(f"{len(cases)} cases -> {args.out} ({os.path.getsize(args.out)} bytes)")


if __name__ == "__main__":
    main()
