"""Build the controller from fovservo's core classes and run it in your own loop.

Case 1 of the paper: a parallel rig (baseline 0.3 m, 640 px cameras with
f = 500 px, so y ∈ [−0.64, 0.64]), the chain NF of Prop. 2.1 in its
affine-factor form on the safe image set, pulled back through the camera
map (∇φ = Dcᵀ∇φ̃, eq. 2.14), and two laws in the same pure-Python loop of a
kinematic point (ẋ = u, each command held for a 30 Hz frame):

* the first-order NF law ``u = −g (DcᵀDc)⁻¹ ∇φ`` (§4), with the barrier;
* classical IBVS ``u = −λ Dc⁻¹ (y − y*)`` (eq. 1.1), the baseline.

The start sits near the left edge of camera 1's view; the loop prints each
law's smallest FOV margin and final distance to the goal. Only numpy is
needed; ``--plot`` draws both image paths (matplotlib).

    python python/examples/classes_loop.py [--plot] [--seconds 8]
"""

import argparse

import numpy as np

import fovservo

FOV = (-0.64, 0.64)
RATE = 30.0  # [Hz]


def run(law_step, rig, x, seconds):
    """The loop: measure, command, hold for a frame. Returns the image path."""
    path = [rig.image(x)]
    for _ in range(int(seconds * RATE)):
        u = law_step(x)
        x = x + u / RATE
        path.append(rig.image(x))
    return x, np.array(path)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plot", action="store_true", help="plot the image paths (needs matplotlib)")
    ap.add_argument("--seconds", type=float, default=8.0)
    args = ap.parse_args()

    rig = fovservo.Rig.parallel(0.3, FOV)
    goal = np.array([-0.2, 0.1])  # y*: where the point should appear in both images
    nf = fovservo.ChainNf(FOV[0], FOV[1], [0.0, 0.05, 0.0], 1.5, goal, form="affine")
    phi = fovservo.Pullback(rig, nf)
    nf_law = fovservo.FirstOrder(gain=1.0, metric="image", speed_limit=1.0, barrier=True)
    classical = fovservo.Classical.for_point(rig, goal, gain=1.0, speed_limit=1.0)

    start = np.array([-0.62, 1.4])
    print(f"start x = {start}, image {np.round(rig.image(start), 4)}, φ = {phi.value(start):.4f}")
    print(f"goal  x* = {np.round(phi.goal_point, 4)}, image {goal}")
    laws = {
        "NF first order": lambda x: nf_law.command(phi, x),
        "classical IBVS": lambda x: classical.velocity(*rig.image_and_jacobian(x)),
    }
    paths = {}
    for name, step in laws.items():
        x, path = run(step, rig, start, args.seconds)
        margin = min(min(y[0] - FOV[0], FOV[1] - y[0], y[1] - FOV[0], FOV[1] - y[1]) for y in path)
        err = np.linalg.norm(x - phi.goal_point)
        print(f"{name}: distance to the goal {err:.2e} m, smallest FOV margin {margin:.4f}")
        paths[name] = path

    if args.plot:
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed; no plot")
            return
        fig, ax = plt.subplots(figsize=(5, 5))
        for name, path in paths.items():
            ax.plot(path[:, 0], path[:, 1], label=name)
        ax.plot(*goal, "k*", label="goal y*")
        ax.set_xlim(*FOV)
        ax.set_ylim(*FOV)
        ax.set_xlabel("y1 (camera 1)")
        ax.set_ylabel("y2 (camera 2)")
        ax.set_title("image paths in the safe set J")
        ax.legend()
        plt.show()


if __name__ == "__main__":
    main()
