"""Consensus: twelve robots meet on a cycle graph (rps's graph), rps's SI barrier on the points.

An rps 2.1 script with its imports swapped for nidmpc's (graph and barrier stay rps's); for
PMPC change ``create_si_to_uni_mapping`` to ``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary
from rps.utilities.graph import cycleGL, topological_neighbors

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.misc import generate_random_poses
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 12
iterations = 600
np.random.seed(14)
initial_conditions = generate_random_poses(N, spacing=0.5, width=2.8, height=1.7)

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)
L = cycleGL(N)

for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    dxi = np.zeros((2, N))
    for i in range(N):
        for j in topological_neighbors(L, i):
            dxi[:, i] += xi[:, j] - xi[:, i]
    norms = np.hypot(*dxi)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxi = barrier(dxi, xi)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

x = r.get_poses()
task_error = float(np.mean(np.hypot(*(x[:2] - x[:2].mean(axis=1, keepdims=True)))))
print(f"mean distance of the robots from their centroid: {task_error:.4f} m")
r.step()
r.debug()
