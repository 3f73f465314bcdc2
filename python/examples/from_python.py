"""A controller of your own, in Python, in armlab's Rust loop: its robustness table beside the
built-ins, and a Matplotlib figure of its run on the paper scenario.

Needs Matplotlib (`pip install "./python[examples]"`). Writes the figure to the path given as
its argument, or to from_python.png in the temporary folder."""

import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import armlab


class ImpedanceGravity(armlab.Controller):
    """Cartesian impedance plus the model's gravity: τ = Jᵀ(K (X_d − X) + B (Ẋ_d − Ẋ)) + g(q),
    with g(q) = h(q, 0) from the controller's (10% wrong) model."""

    name = "impedance"
    description = "Cartesian impedance plus gravity (Python)"
    params = {"k": 3000.0, "b": 300.0}  # its table [controller.impedance]: N/m and N·s/m
    rate = ("k", "K", 100.0, 10000.0)  # what `armlab.margins` scans

    def control(self, obs):
        m = obs.model
        force = self.params["k"] * (obs.x_des - obs.x) + self.params["b"] * (obs.xd_des - obs.xd)
        return m.J(obs.q).T @ force + m.h(obs.q, np.zeros(2))


mine = ImpedanceGravity()

# The robustness suite (scenarios/robustness: 16 effects), ct and u beside it.
rows = armlab.robustness(controllers=["ct", "u", mine])
print("| effect | ct (mm) | u (mm) | impedance (mm) |")
print("|---|---:|---:|---:|")
for row in rows:
    cells = ["DIVERGED" if r["diverged"] else f"{1e3 * r['rms_error_late_m']:.3f}" for r in row["runs"]]
    print(f"| {row['effect']} | " + " | ".join(cells) + " |")

# One run of each on the paper scenario, and the figure.
sc = armlab.load_scenario()
runs = {name: armlab.run(sc, c) for name, c in [("ct", "ct"), ("u", "u"), ("impedance", mine)]}
fig, (path, err) = plt.subplots(1, 2, figsize=(11, 4.2))
r = runs["impedance"]
path.plot(r.x_des[:, 0], r.x_des[:, 1], color="tab:cyan", lw=4, alpha=0.6, label="desired path $X_d$")
path.plot(r.x[:, 0], r.x[:, 1], color="black", lw=1, label="impedance: actual $X$")
path.plot(*r.x[0], "ko")
path.set(xlabel="x (m)", ylabel="y (m)", title="path in the x–y plane", aspect="equal")
path.legend(loc="lower left", fontsize=8)
for name, run in runs.items():
    err.semilogy(run.t, np.linalg.norm(run.error, axis=1), label=f"{name}: late rms {1e3 * run.summary['rms_error_late_m']:.2f} mm")
err.set(xlabel="time t (s)", ylabel="‖E‖ (m)", title="tracking error on the paper scenario")
err.legend(fontsize=8)
fig.tight_layout()
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.gettempdir()) / "from_python.png"
fig.savefig(out, dpi=110)
print(f"wrote {out}")
