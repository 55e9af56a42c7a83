"""Leader-follower: a leader visits four waypoints, three followers keep 0.3 m behind along a
line graph, rps's SI barrier on the NID points.

An rps 2.1 script with its imports swapped for nidmpc's (graph and barrier stay rps's); for
PMPC change ``create_si_to_uni_mapping`` to ``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary
from rps.utilities.graph import lineGL, topological_neighbors

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.misc import create_at_position
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 4
iterations = 900
initial_conditions = np.array([[0.9, 0.5, 0.1, -0.3], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]])
waypoints = np.array([[1.0, 1.0, -1.0, -1.0], [0.6, -0.6, -0.6, 0.6]])
spacing = 0.3

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
leader_controller = create_si_position_controller(velocity_magnitude_limit=0.1)
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)
at_position = create_at_position(position_error=0.05)
L = lineGL(N)
state = 0
gaps = []

for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    dxi = np.zeros((2, N))
    for i in range(1, N):
        for j in topological_neighbors(L, i):
            offset = xi[:, j] - xi[:, i]
            dxi[:, i] += (np.sum(offset**2) - spacing**2) * offset * 3.0
    if at_position(xi[:, :1], waypoints[:, state : state + 1])[0]:
        state = (state + 1) % waypoints.shape[1]
    dxi[:, :1] = leader_controller(xi[:, :1], waypoints[:, state : state + 1])
    norms = np.hypot(*dxi)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxi = barrier(dxi, xi)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    gaps.append([np.hypot(*(x[:2, i] - x[:2, i - 1])) - spacing for i in range(1, N)])
    r.step()

task_error = float(np.sqrt(np.mean(np.square(gaps[-300:]))))
print(f"RMS error of the followers' gaps over the last 300 steps: {task_error:.4f} m")
x = r.get_poses()
r.step()
r.debug()
