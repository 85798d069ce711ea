#!/usr/bin/env python3
"""Hold the Rust Panda model against MuJoCo, an independent engine.

Builds an MJCF of the bare Panda (and of the Panda with the blade) from the
same published numbers (modified DH frames, Gaz et al. inertias), then
compares end-effector pose, Jacobian, mass matrix, Coriolis and gravity
torques at random joint states with `cargo run --example model_dump`.

Run by hand (needs `pip install mujoco`):
    python3 tools/checks/model_vs_mujoco.py [--samples 200]
Exit 0 when every quantity agrees within the tolerance, 1 otherwise.
"""
import argparse
import json
import math
import subprocess
import sys

import mujoco
import numpy as np

DH = [  # a, d, alpha
    (0.0, 0.333, 0.0), (0.0, 0.0, -math.pi / 2), (0.0, 0.316, math.pi / 2),
    (0.0825, 0.0, math.pi / 2), (-0.0825, 0.384, -math.pi / 2),
    (0.0, 0.0, math.pi / 2), (0.088, 0.0, math.pi / 2),
]
LINKS = [  # mass, com, Ixx Iyy Izz Ixy Ixz Iyz
    (4.970684, (0.003875, 0.002081, -0.04762), (0.70337, 0.70661, 0.009117, -1.39e-4, 6.772e-3, 1.9169e-2)),
    (0.646926, (-0.003141, -0.02872, 0.003495), (7.962e-3, 2.811e-2, 2.5995e-2, -3.925e-3, 1.0254e-2, 7.04e-4)),
    (3.228604, (0.027518, 0.039252, -0.066502), (3.7242e-2, 3.6155e-2, 1.083e-2, -4.761e-3, -1.1396e-2, -1.2805e-2)),
    (3.587895, (-0.05317, 0.104419, 0.027454), (2.5853e-2, 1.9552e-2, 2.8323e-2, 7.796e-3, -1.332e-3, 8.641e-3)),
    (1.225946, (-0.011953, 0.041065, -0.038437), (3.5549e-2, 2.9474e-2, 8.627e-3, -2.117e-3, -4.037e-3, 2.29e-4)),
    (1.666555, (0.060149, -0.014117, -0.010517), (1.964e-3, 4.354e-3, 5.433e-3, 1.09e-4, -1.158e-3, 3.41e-4)),
    (0.735522, (0.010517, -0.004252, 0.061597), (1.2516e-2, 1.0027e-2, 4.815e-3, -4.28e-4, -1.196e-3, -7.41e-4)),
]
Q_MIN = [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]
Q_MAX = [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973]
# The default blade: 0.18 x 0.002 x 0.15 m box of 0.3 kg hanging from the flange.
BLADE = dict(length=0.18, thickness=0.002, reach=0.15, mass=0.3)


def mjcf(with_blade):
    xml = ['<mujoco><option gravity="0 0 -9.81" integrator="RK4"/><worldbody>']
    close = 0
    for i, ((a, d, alpha), (m, com, inertia)) in enumerate(zip(DH, LINKS)):
        pos = (a, -math.sin(alpha) * d, math.cos(alpha) * d)
        quat = (math.cos(alpha / 2), math.sin(alpha / 2), 0.0, 0.0)
        xml.append(
            f'<body name="link{i+1}" pos="{pos[0]!r} {pos[1]!r} {pos[2]!r}" '
            f'quat="{quat[0]!r} {quat[1]!r} {quat[2]!r} {quat[3]!r}">'
            f'<joint name="j{i+1}" axis="0 0 1"/>'
            f'<inertial mass="{m!r}" pos="{com[0]!r} {com[1]!r} {com[2]!r}" '
            f'fullinertia="{" ".join(repr(x) for x in inertia)}"/>'
        )
        close += 1
    reach = BLADE["reach"] if with_blade else 0.0
    if with_blade:
        a, b, c, mb = BLADE["length"], BLADE["thickness"], BLADE["reach"], BLADE["mass"]
        diag = (mb * (b * b + c * c) / 12, mb * (a * a + c * c) / 12, mb * (a * a + b * b) / 12)
        xml.append(
            f'<body name="blade" pos="0 0 {0.107 + c / 2!r}">'
            f'<inertial mass="{mb!r}" pos="0 0 0" diaginertia="{diag[0]!r} {diag[1]!r} {diag[2]!r}"/></body>'
        )
    xml.append(f'<site name="ee" pos="0 0 {0.107 + reach!r}"/>')
    xml.append("</body>" * close + "</worldbody></mujoco>")
    return "".join(xml)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    rows = []
    for k in range(args.samples):
        tool = k % 2
        q = rng.uniform(Q_MIN, Q_MAX)
        dq = rng.uniform(-2.0, 2.0, 7)
        rows.append((tool, q, dq))
    inp = "\n".join(" ".join(repr(float(x)) for x in [t, *q, *dq]) for t, q, dq in rows) + "\n"
    out = subprocess.run(
        ["cargo", "run", "-q", "--release", "-p", "robochop-shared", "--example", "model_dump"],
        input=inp, capture_output=True, text=True, check=True,
    ).stdout.strip().splitlines()
    models = {t: mujoco.MjModel.from_xml_string(mjcf(bool(t))) for t in (0, 1)}
    worst = {k: 0.0 for k in ("ee_pos", "ee_rot", "jac", "mass", "coriolis", "gravity")}
    for (tool, q, dq), line in zip(rows, out):
        r = json.loads(line)
        m = models[tool]
        d = mujoco.MjData(m)
        d.qpos[:] = q
        d.qvel[:] = 0
        mujoco.mj_forward(m, d)
        gravity = d.qfrc_bias.copy()
        site = m.site("ee").id
        jp = np.zeros((3, 7)); jr = np.zeros((3, 7))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        full = np.zeros((7, 7)); mujoco.mj_fullM(m, d, full)
        pos = d.site_xpos[site].copy(); rot = d.site_xmat[site].reshape(3, 3).copy()
        d.qvel[:] = dq
        mujoco.mj_forward(m, d)
        coriolis = d.qfrc_bias - gravity
        quat = np.array(r["ee_quat_wxyz"]); rq = np.zeros(9); mujoco.mju_quat2Mat(rq, quat)
        worst["ee_pos"] = max(worst["ee_pos"], np.abs(pos - r["ee_pos"]).max())
        worst["ee_rot"] = max(worst["ee_rot"], np.abs(rot - rq.reshape(3, 3)).max())
        worst["jac"] = max(worst["jac"], np.abs(np.vstack([jp, jr]) - np.array(r["jac"])).max())
        worst["mass"] = max(worst["mass"], np.abs(full - np.array(r["mass"])).max())
        worst["coriolis"] = max(worst["coriolis"], np.abs(coriolis - r["coriolis"]).max())
        worst["gravity"] = max(worst["gravity"], np.abs(gravity - r["gravity"]).max())
    tol = 1e-9
    print(json.dumps({"samples": len(rows), "mujoco": mujoco.__version__, "max_abs_error": worst, "tolerance": tol}, indent=2))
    sys.exit(0 if all(v < tol for v in worst.values()) else 1)


if __name__ == "__main__":
    main()
