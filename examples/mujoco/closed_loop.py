"""The Panda's eye-to-hand stereo servo closed in MuJoCo, on rendered pixels.

MuJoCo integrates the vendored Panda URDF (RK4, 1/900 s steps; damping,
armature and friction loss zeroed; fingers welded closed, as in fovservo's
model). Two cameras sit at the rig's poses; each frame (30 Hz) both are
rendered offscreen at 320 × 240, the red marker sphere on the flange is found
as a sub-pixel intensity-weighted centroid, scaled to the 640 × 480
calibration, and sent with the joint state to fovservo's servo, which runs
as a co-process (`cargo run --release -p fovservo-sim --example panda_servo`).
The command computed from a frame is applied one frame later (one frame of
latency) and held until the next frame.

    MUJOCO_GL=egl python closed_loop.py --law nf --starts 50 --out out/nf.json
    MUJOCO_GL=egl python closed_loop.py --law classical --starts 50 --out out/classical.json
    MUJOCO_GL=egl python closed_loop.py --law cbf-qp --starts 50 --out out/cbf-qp.json
    python closed_loop.py --exact --starts 1 --out out/exact.json     # no rendering: exact pinhole pixels

The laws are those of `fovservo compare panda-stereo-sampled`: `nf` (with the
predictive shield), `classical` (classical-pd, λ tuned to the NF's slowest
local frequency at the goal) and `cbf-qp` (that law filtered by the CBF-QP).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from panda_model import ARM_JOINTS, comparable, load_spec  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
RATE = 30.0
SUBSTEPS = 30
RENDER_W, RENDER_H = 320, 240
MARKER_RADIUS = 0.015


def servo_binary():
    exe = os.path.join(ROOT, "target", "release", "examples", "panda_servo")
    if not os.path.exists(exe):
        subprocess.run(
            ["cargo", "build", "--release", "-p", "fovservo-sim", "--example", "panda_servo"], cwd=ROOT, check=True
        )
    return exe


def rot_to_quat(r):
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r).flatten())
    return q


def build(setup):
    spec = load_spec()
    # Weld the fingers closed (fovservo locks them at 0): drop their slides
    # and the mimic equality MuJoCo made of the URDF's <mimic>.
    for e in list(spec.equalities):
        spec.delete(e)
    for name in ("panda_finger_joint1", "panda_finger_joint2"):
        spec.delete(spec.joint(name))
    # The URDF import discards visual-only geoms; the marker is one.
    spec.compiler.discardvisual = False
    link7 = spec.body("panda_link7")
    g = link7.add_geom()
    g.type = mujoco.mjtGeom.mjGEOM_SPHERE
    g.size = [MARKER_RADIUS, 0, 0]
    g.pos = setup["marker_link7"]
    g.rgba = [1, 0, 0, 1]
    g.contype = 0
    g.conaffinity = 0
    g.density = 0.0
    spec.visual.headlight.ambient = [1, 1, 1]
    spec.visual.headlight.diffuse = [0, 0, 0]
    spec.visual.headlight.specular = [0, 0, 0]
    axes = np.array(setup["rig_axes"]).T  # columns: rig x (right), y (down), z (optical axis)
    # MuJoCo cameras look along their −z with y up.
    cam_r = np.column_stack([axes[:, 0], -axes[:, 1], -axes[:, 2]])
    f_render = setup["focal"] * RENDER_W / setup["width"]
    fovy = math.degrees(2 * math.atan(RENDER_H / 2 / f_render))
    for name in ("right", "left"):
        c = spec.worldbody.add_camera()
        c.name = name
        c.pos = setup[f"{name}_camera"]
        c.quat = rot_to_quat(cam_r)
        c.fovy = fovy
    model = spec.compile()
    comparable(model)
    model.opt.timestep = 1.0 / (RATE * SUBSTEPS)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    return model


class Rig:
    """The pinhole pair, for the exact pixels (metrics, and --exact)."""

    def __init__(self, setup):
        self.axes = np.array(setup["rig_axes"]).T
        self.right = np.array(setup["right_camera"])
        self.left = np.array(setup["left_camera"])
        self.f = setup["focal"]
        self.w = setup["width"]
        self.h = setup["height"]

    def pixels(self, x):
        out = []
        for c in (self.left, self.right):
            p = self.axes.T @ (x - c)
            if p[2] <= 1e-9:
                return None
            out += [self.f * p[0] / p[2] + self.w / 2, self.f * p[1] / p[2] + self.h / 2]
        return out  # uL vL uR vR

    def margin(self, px):
        if px is None:
            return -1.0
        return min(px[0], self.w - px[0], px[1], self.h - px[1], px[2], self.w - px[2], px[3], self.h - px[3])


def centroid(img):
    red = img[..., 0].astype(float)
    mask = (red > 40) & (img[..., 1] < 40)
    w = red * mask
    s = w.sum()
    if s <= 0:
        return None
    ii, jj = np.indices(w.shape)
    return ((w * (jj + 0.5)).sum() / s, (w * (ii + 0.5)).sum() / s)


def run(model, setup, rig, q0, law_proc, exact, t_end, renderer, tol_px=2.0):
    data = mujoco.MjData(model)
    dofs = [model.jnt_dofadr[model.joint(n).id] for n in ARM_JOINTS]
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINTS]
    link7 = model.body("panda_link7").id
    marker = np.array(setup["marker_link7"])
    goal = setup["goal_pixels"]
    data.qpos[qadr] = q0
    mujoco.mj_forward(model, data)

    def marker_world():
        return data.xpos[link7] + data.xmat[link7].reshape(3, 3) @ marker

    frames = []
    min_margin = math.inf
    last_above = 0.0
    centroid_err = []
    dropped = 0
    failed_solves = 0
    trace = []
    outcome = "timeout"
    steps = int(round(t_end * RATE))
    t = 0.0
    err = math.inf
    for k in range(steps):
        q = data.qpos[qadr].copy()
        qd = data.qvel[dofs].copy()
        trace.append({"t": k / RATE, "q": q.tolist(), "q_dot": qd.tolist()})
        truth = rig.pixels(marker_world())
        if exact:
            measured = truth
        else:
            measured = []
            for cam in ("left", "right"):
                renderer.update_scene(data, camera=cam)
                c = centroid(renderer.render())
                if c is None:
                    measured = None
                    break
                measured += [c[0] * setup["width"] / RENDER_W, c[1] * setup["height"] / RENDER_H]
            if measured is not None and truth is not None:
                centroid_err.append(max(abs(a - b) for a, b in zip(measured, truth)))
        frames.append((measured, q))
        if k >= 1 and frames[k - 1][0] is not None:
            m, qf = frames[k - 1]
            line = " ".join(f"{v:.17e}" for v in list(m) + list(qf) + list(q) + list(qd))
        else:
            if k >= 1:
                dropped += 1
            line = "none " + " ".join(f"{v:.17e}" for v in list(q) + list(qd))
        law_proc.stdin.write(line + "\n")
        law_proc.stdin.flush()
        reply = law_proc.stdout.readline().split()
        tau = np.array([float(v) for v in reply[:7]])
        failed_solves += int(reply[9])
        data.qfrc_applied[:] = 0.0
        data.qfrc_applied[dofs] = tau
        exited = False
        for _ in range(SUBSTEPS):
            mujoco.mj_step(model, data)
            t = data.time
            px = rig.pixels(marker_world())
            mg = rig.margin(px)
            min_margin = min(min_margin, mg)
            if mg < 0:
                exited = True
                break
            err = max(abs(a - b) for a, b in zip(px, goal))
            if err > tol_px:
                last_above = t
        if exited:
            outcome = "fov-exit"
            break
        if not exact and err <= 0.5 * tol_px and t - last_above > 1.0:
            outcome = "converged"
            break
    if outcome == "timeout" and err <= tol_px:
        outcome = "converged"
    return {
        "outcome": outcome,
        "time_to_goal": last_above,
        "min_fov_margin_px": min_margin,
        "final_pixel_error": err,
        "dropped_frames": dropped,
        "failed_solves": failed_solves,
        "centroid_error_px_max": max(centroid_err) if centroid_err else None,
        "centroid_error_px_mean": float(np.mean(centroid_err)) if centroid_err else None,
        "trace": trace,
        "t_end": t,
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--law", default="nf", choices=["nf", "classical", "cbf-qp"])
    ap.add_argument("--starts", type=int, default=50)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--t-end", type=float, default=15.0)
    ap.add_argument("--exact", action="store_true", help="exact pinhole pixels instead of rendered ones")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    exe = servo_binary()
    setup = json.loads(subprocess.run([exe, "setup", str(args.starts), str(args.seed)], capture_output=True, check=True, text=True).stdout)
    model = build(setup)
    rig = Rig(setup)
    renderer = None if args.exact else mujoco.Renderer(model, RENDER_H, RENDER_W)
    law = subprocess.Popen([exe, "serve", args.law], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    results = []
    t0 = time.time()
    for i, q0 in enumerate(setup["starts"]):
        r = run(model, setup, rig, np.array(q0), law, args.exact, args.t_end, renderer)
        r["start"] = i
        if not args.exact:
            r.pop("trace")
        results.append(r)
        print(
            f"start {i}: {r['outcome']} t_goal {r['time_to_goal']:.2f} s margin {r['min_fov_margin_px']:.1f} px "
            f"final {r['final_pixel_error']:.2f} px centroid err {r['centroid_error_px_max']} ({time.time() - t0:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
    law.stdin.close()
    law.wait()
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump({"law": args.law, "exact": args.exact, "seed": args.seed, "runs": results}, f)


if __name__ == "__main__":
    main()
