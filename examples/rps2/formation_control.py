"""Formation control: six robots into a 2 x 3 grid of side 0.5 m by distance-based feedback,
rps's heading map and SI barrier on the bodies.

An rps 2.1 script with its imports swapped for nidmpc's (the barrier stays rps's); for PMPC
change ``create_si_to_uni_dynamics`` to ``create_pmpc_si_to_uni_dynamics``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary
from rps.utilities.graph import topological_neighbors

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.misc import generate_random_poses
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_dynamics

N = 6
iterations = 900
np.random.seed(15)
initial_conditions = generate_random_poses(N, spacing=0.45, width=2.0, height=1.4)

# Grid slots 0 1 2 / 3 4 5 with side d; every pair is an edge (the complete graph), so the
# only formations with all distances right are the grid, moved, turned or mirrored.
d = 0.5
slots = np.array([[-d, 0, d, -d, 0, d], [d / 2, d / 2, d / 2, -d / 2, -d / 2, -d / 2]])
edges = [(i, j) for i in range(N) for j in range(i + 1, N)]
L = np.zeros((N, N))
weights = np.zeros((N, N))
for i, j in edges:
    L[i, j] = L[j, i] = -1
    L[i, i] += 1
    L[j, j] += 1
    weights[i, j] = weights[j, i] = np.hypot(*(slots[:, i] - slots[:, j]))

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn = create_si_to_uni_dynamics(linear_velocity_gain=1.0, angular_velocity_limit=np.pi)
barrier = create_si_barrier_certificate_with_boundary()
gain = 2.0

for _ in range(iterations):
    x = r.get_poses()
    dxi = np.zeros((2, N))
    for i in range(N):
        for j in topological_neighbors(L, i):
            error = np.sum((x[:2, i] - x[:2, j]) ** 2) - weights[i, j] ** 2
            dxi[:, i] += gain * error * (x[:2, j] - x[:2, i])
    norms = np.hypot(*dxi)
    limit = 0.75 * r.MAX_LINEAR_VELOCITY
    dxi[:, norms > limit] *= limit / norms[norms > limit]
    dxi = barrier(dxi, x[:2])
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

x = r.get_poses()
task_error = float(
    np.sqrt(np.mean([(np.hypot(*(x[:2, i] - x[:2, j])) - weights[i, j]) ** 2 for i, j in edges]))
)
print(f"RMS error of the formation's edge lengths: {task_error:.4f} m")
r.step()
r.debug()
