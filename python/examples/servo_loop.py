"""Servo a point with fovservo's measurement-first servo, in a pure-Python loop.

A rectified stereo pair (640×480 px, f = 500 px, 0.2 m baseline) watches a
feature on a kinematic robot (ẋ = u). Every 1/30 s the cameras take a frame;
the frame reaches the controller one frame late. The servo turns each frame's
pixels into a velocity command, held until the next frame, and the loop
moves the robot. Only numpy is needed; with matplotlib installed,
``--plot`` draws the image paths in both cameras.

    python python/examples/servo_loop.py [--plot] [--seconds 6]
"""

import argparse

import numpy as np

import fovservo

FOCAL, WIDTH, HEIGHT, BASELINE = 500.0, 640.0, 480.0, 0.2
RATE, LATENCY = 30.0, 1  # [Hz], [frames]


def pixels(x):
    """What the pair sees of the point x = (X, Y, Z) [m]: [[u, v] left, [u, v] right].

    Camera 1 (right) sits at +δ/2 on the rig's x axis, camera 2 (left) at −δ/2;
    normalised y1 = (X − δ/2)/Z, y2 = (X + δ/2)/Z, y3 = Y/Z; pixels u = c + f y.
    """
    X, Y, Z = x
    cx, cy = WIDTH / 2, HEIGHT / 2
    v = cy + FOCAL * Y / Z
    right = [cx + FOCAL * (X - BASELINE / 2) / Z, v]
    left = [cx + FOCAL * (X + BASELINE / 2) / Z, v]
    return np.array([left, right])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plot", action="store_true", help="plot the image paths (needs matplotlib)")
    ap.add_argument("--seconds", type=float, default=6.0)
    args = ap.parse_args()

    # The goal image: the point 1 m in front of the pair, 5 cm below its axis.
    goal = np.array([-0.1, 0.1, 0.05])
    servo = fovservo.Servo.stereo(FOCAL, WIDTH, HEIGHT, BASELINE, goal, gain=1.0, speed_limit=0.5)
    goal_point = np.array([0.0, 0.05, BASELINE / (goal[1] - goal[0])])

    x = np.array([0.3, -0.2, 2.2])  # the start [m]
    waiting = []  # frames waiting out the latency: (time taken, pixels)
    path, margins, dropped = [pixels(x)], [], 0
    steps = int(args.seconds * RATE)
    for k in range(steps):
        t = k / RATE
        waiting.append((t, pixels(x)))
        if len(waiting) > LATENCY:
            taken, px = waiting.pop(0)
            out = servo.command(px, taken, t)
        else:
            out = servo.unusable(t)  # no frame delivered yet: the safe fallback
        if out["dropped"] is not None:
            dropped += 1
        else:
            margins.append(out["diagnostics"]["fov_margin"])
        x = x + out["command"] / RATE  # the command is held until the next frame
        path.append(pixels(x))

    err = np.linalg.norm(x - goal_point)
    print(f"after {args.seconds:g} s: x = {np.round(x, 4)}, distance to the goal {err:.2e} m")
    print(f"{steps} frames, {dropped} without a command (latency), smallest FOV margin {min(margins):.4f}")

    if args.plot:
        try:
            import matplotlib.pyplot as plt
        except ImportError:
            print("matplotlib is not installed; no plot")
            return
        path = np.array(path)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for cam, name in ((0, "left"), (1, "right")):
            ax.plot(path[:, cam, 0], path[:, cam, 1], label=f"{name} camera")
        ax.set_xlim(0, WIDTH)
        ax.set_ylim(HEIGHT, 0)
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.set_title("the feature in both images")
        ax.legend()
        plt.show()


if __name__ == "__main__":
    main()
