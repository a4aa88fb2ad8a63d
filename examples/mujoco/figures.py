"""Figures and the summary table of the MuJoCo cross-check (docs/panda.md).

    python figures.py     # reads docs/panda/*.json(l), writes docs/panda/*.png and prints the table
"""

import json
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DOCS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "panda")
LAWS = (("nf", "tab:blue"), ("classical", "tab:orange"), ("cbf-qp", "tab:green"))


def load(name):
    with open(os.path.join(DOCS, name)) as f:
        return json.load(f)


def table():
    rows = []
    for law, _ in LAWS:
        runs = load(f"mujoco_{law}.json")["runs"]
        conv = [r for r in runs if r["outcome"] == "converged"]
        count = {k: sum(r["outcome"] == k for r in runs) for k in ("converged", "timeout", "fov-exit")}
        rows.append(
            (
                law,
                len(runs),
                count["converged"],
                count["timeout"],
                count["fov-exit"],
                min(r["min_fov_margin_px"] for r in runs),
                float(np.median([r["min_fov_margin_px"] for r in runs])),
                float(np.median([r["final_pixel_error"] for r in runs])),
                float(np.median([r["time_to_goal"] for r in conv])) if conv else float("nan"),
                float(np.median([r["centroid_error_px_max"] for r in runs])),
                sum(r.get("failed_solves", 0) for r in runs),
            )
        )
    print("| law | starts | converged | timeout | FOV exits | min FOV margin [px] | median min margin [px] | median final error [px] | median time to goal (converged) [s] | median of per-run max centroid error [px] | failed solves |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print("| {} | {} | {} | {} | {} | {:.2f} | {:.1f} | {:.2f} | {:.2f} | {:.2f} | {} |".format(*r))
    return rows


def margins_figure():
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for law, c in LAWS:
        runs = load(f"mujoco_{law}.json")["runs"]
        m = sorted(r["min_fov_margin_px"] for r in runs)
        ax[0].plot(m, np.arange(1, len(m) + 1) / len(m), label=law, color=c)
        t = sorted(r["time_to_goal"] for r in runs if r["outcome"] == "converged")
        ax[1].plot(t, np.arange(1, len(t) + 1) / len(runs), label=law, color=c)
    ax[0].set_xlabel("smallest FOV margin along the run [px]")
    ax[0].set_ylabel("share of starts")
    ax[0].axvline(0, color="k", lw=0.5)
    ax[1].set_xlabel("time to goal [s] (converged runs)")
    ax[1].set_ylabel("share of starts converged by then")
    for a in ax:
        a.legend()
        a.grid(alpha=0.3)
    fig.suptitle("Panda in MuJoCo, rendered pixels, 30 Hz, one frame late: 50 starts")
    fig.tight_layout()
    fig.savefig(os.path.join(DOCS, "mujoco_margins_and_times.png"), dpi=110)


def trajectory_difference(law):
    mj = load(f"mujoco_exact_{law}.json")["runs"][0]["trace"]
    with open(os.path.join(DOCS, f"fovservo_reference_{law}.jsonl")) as f:
        fs = [json.loads(line) for line in f]
    n = min(len(mj), len(fs))
    t = np.array([fs[i]["t"] for i in range(n)])
    tm = np.array([mj[i]["t"] for i in range(n)])
    assert np.abs(t - tm).max() < 1e-9, "the two traces are not at the same frame times"
    dq = np.array([np.abs(np.array(mj[i]["q"]) - np.array(fs[i]["q"])).max() for i in range(n)])
    dv = np.array([np.abs(np.array(mj[i]["q_dot"]) - np.array(fs[i]["q_dot"])).max() for i in range(n)])
    q = np.array([fs[i]["q"] for i in range(n)])
    return t, q, dq, dv


def trajectory_figure():
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    t, q, _, _ = trajectory_difference("nf")
    ax[0].plot(t, q)
    ax[0].set_xlabel("t [s]")
    ax[0].set_ylabel("q [rad] (fovservo, nf)")
    ax[0].set_title("joint trajectory, start 0, nf")
    for law, c in LAWS:
        t, _, dq, dv = trajectory_difference(law)
        ax[1].semilogy(t, np.maximum(dq, 1e-18), color=c, label=f"{law}: max |Δq| [rad]")
        ax[1].semilogy(t, np.maximum(dv, 1e-18), color=c, ls="--", label=f"{law}: max |Δq̇| [rad/s]")
        print(
            f"{law}: trajectory difference over {t[-1]:.2f} s ({len(t)} frames): "
            f"max |Δq| = {dq.max():.2e} rad, max |Δq̇| = {dv.max():.2e} rad/s"
        )
    ax[1].set_xlabel("t [s]")
    ax[1].legend(fontsize=8)
    ax[1].grid(alpha=0.3)
    ax[1].set_title("MuJoCo against fovservo, exact pixels, start 0")
    fig.tight_layout()
    fig.savefig(os.path.join(DOCS, "mujoco_vs_fovservo.png"), dpi=110)


if __name__ == "__main__":
    table()
    margins_figure()
    trajectory_figure()
