"""Load the vendored Panda URDF into MuJoCo with dynamics comparable to fovservo's.

The URDF's visual and collision elements reference meshes the repository does
not ship; they are stripped before loading, so the bodies carry exactly the
URDF's <inertial> data. Joint damping, armature and friction loss are zeroed.
The two finger slides stay in the model (MuJoCo reads them from the URDF);
fovservo locks them at 0, so comparisons hold the fingers at q = q̇ = 0 and
take the arm's 7×7 block.
"""

import os
import xml.etree.ElementTree as ET

import mujoco

HERE = os.path.dirname(os.path.abspath(__file__))
URDF = os.path.join(HERE, "..", "..", "crates", "fovservo-sim", "data", "franka_panda", "panda.urdf")
ARM_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def stripped_urdf_text(path=URDF):
    """The URDF without visual/collision elements, with MuJoCo's compiler extension."""
    tree = ET.parse(path)
    root = tree.getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    ext = ET.SubElement(root, "mujoco")
    ET.SubElement(ext, "compiler", discardvisual="true", fusestatic="false", balanceinertia="false")
    return ET.tostring(root, encoding="unicode")


def load_spec(path=URDF):
    """An MjSpec of the Panda (no geoms), ready for cameras and markers."""
    return mujoco.MjSpec.from_string(stripped_urdf_text(path))


def comparable(model):
    """Zero damping, armature and friction loss in place; return the arm's dof indices."""
    model.dof_damping[:] = 0.0
    model.dof_armature[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    return [model.jnt_dofadr[model.joint(n).id] for n in ARM_JOINTS]


def load_model(path=URDF):
    model = load_spec(path).compile()
    dofs = comparable(model)
    return model, dofs
