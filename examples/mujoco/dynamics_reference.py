"""Writes MuJoCo's mass matrix, bias force, gravity, flange position and Jacobian
of the vendored Panda at random states, for fovservo's Rust test (which then
runs without MuJoCo).

    python examples/mujoco/dynamics_reference.py > crates/fovservo-sim/data/franka_panda/mujoco_reference.json
"""

import json
import sys

import mujoco
import numpy as np

from panda_model import ARM_JOINTS, load_model

FLANGE_OFFSET = 0.107  # panda_joint8: link8's origin is 0.107 m along link7's z


def main(states=24, seed=7):
    model, dofs = load_model()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    qadr = [model.jnt_qposadr[model.joint(n).id] for n in ARM_JOINTS]
    lo = np.array([model.jnt_range[model.joint(n).id][0] for n in ARM_JOINTS])
    hi = np.array([model.jnt_range[model.joint(n).id][1] for n in ARM_JOINTS])
    link7 = model.body("panda_link7").id
    out = []
    for _ in range(states):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1.5, 1.5, size=7)
        data.qpos[:] = 0.0
        data.qvel[:] = 0.0
        data.qpos[qadr] = q
        data.qvel[dofs] = qd
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        m = full[np.ix_(dofs, dofs)]
        bias = data.qfrc_bias[dofs].copy()
        # mj_inverse at q̈ = 0 gives the same bias; record it as the check.
        data.qacc[:] = 0.0
        mujoco.mj_inverse(model, data)
        inverse = data.qfrc_inverse[dofs].copy()
        point = data.xpos[link7] + data.xmat[link7].reshape(3, 3) @ np.array([0.0, 0.0, FLANGE_OFFSET])
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, None, point, link7)
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        gravity = data.qfrc_bias[dofs].copy()
        out.append(
            {
                "q": q.tolist(),
                "q_dot": qd.tolist(),
                "mass_matrix": m.tolist(),
                "bias": bias.tolist(),
                "inverse_at_zero_acceleration": inverse.tolist(),
                "gravity": gravity.tolist(),
                "flange": point.tolist(),
                "flange_jacobian": jacp[:, dofs].tolist(),
            }
        )
    json.dump(
        {
            "generator": "examples/mujoco/dynamics_reference.py",
            "mujoco": mujoco.__version__,
            "gravity": model.opt.gravity.tolist(),
            "flange_offset_link7_z": FLANGE_OFFSET,
            "states": out,
        },
        sys.stdout,
        indent=1,
    )
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
