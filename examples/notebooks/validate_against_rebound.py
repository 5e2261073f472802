# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # DirectGravity + our leapfrog against rebound IAS15 on a Plummer sphere
#
# A validation notebook in jupytext percent format: run it as a script
# (`python examples/notebooks/validate_against_rebound.py`), or open it in
# Jupyter with jupytext installed (`jupytext --to notebook` makes an .ipynb).
# The test suite executes it (tests/test_examples.py); every claim below is an
# `assert`.
#
# Set-up: N = 256 equal-mass Plummer sphere in Henon units (G = M = 1,
# E = -1/4, crossing time t_cr = 2 sqrt(2)), Plummer softening eps = 0.05 in
# both codes.

# %%
import numpy as np

from codes.gravity import DirectGravity, ReboundGravity
from codes.ic import plummer

N, EPS, DT = 256, 0.05, 1.0 / 512
T_CROSS = 2.0 * np.sqrt(2.0)
ics = plummer(N, seed=7)
ours = DirectGravity(epsilon=EPS, timestep=DT)
ref = ReboundGravity(epsilon=EPS, integrator="ias15")
for code in (ours, ref):
    code.particles.add_particles(ics)

# %% [markdown]
# ## 1. Forces agree to round-off
# Same softening law, same particles: the accelerations differ only by the
# order of summation.

# %%
a_ours, a_ref = ours.self_field().acceleration, ref.self_field().acceleration
force_rel = np.max(np.linalg.norm(a_ours - a_ref, axis=1) / np.linalg.norm(a_ref, axis=1))
print(f"max relative force difference: {force_rel:.2e}")
assert force_rel < 1e-12

# %% [markdown]
# ## 2. Energy error against time
# KDK leapfrog has a bounded, O(dt^2) energy error; IAS15 is accurate to
# machine precision per step.

# %%
e0_ours = ours.kinetic() + ours.potential()
e0_ref = ref.kinetic() + ref.potential()
times = T_CROSS * np.arange(1, 9) / 8
err_ours, err_ref = [], []
for t in times:
    ours.evolve_model(t)
    ref.evolve_model(t)
    err_ours.append(abs((ours.kinetic() + ours.potential()) / e0_ours - 1))
    err_ref.append(abs((ref.kinetic() + ref.potential()) / e0_ref - 1))
print(f"{'t':>8} {'|dE/E| leapfrog':>16} {'|dE/E| IAS15':>14}")
for t, a, b in zip(times, err_ours, err_ref):
    print(f"{t:8.4f} {a:16.3e} {b:14.3e}")
assert max(err_ours) < 1e-5
assert max(err_ref) < 1e-9

# %% [markdown]
# ## 3. Positions after one crossing time
# N-body orbits diverge exponentially, so agreement is limited by the
# leapfrog's O(dt^2) error amplified over one crossing time; halving dt must
# bring the leapfrog closer to IAS15 by about 4.

# %%
def rms_distance(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


rms = rms_distance(ours.positions, ref.positions)
finer = DirectGravity(epsilon=EPS, timestep=DT / 2)
finer.particles.add_particles(ics)
finer.evolve_model(T_CROSS)
rms_fine = rms_distance(finer.positions, ref.positions)
print(f"rms position difference after t_cr: dt = {DT:.5f}: {rms:.2e};  dt/2: {rms_fine:.2e}; ratio {rms / rms_fine:.2f}")
assert rms < 1e-4
assert 3.0 < rms / rms_fine < 5.0
