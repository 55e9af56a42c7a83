"""Barrier certificates: ten robots swap sides of a circle, rps's SI barrier on the NID points.

An rps 2.1 script with its imports swapped for nidmpc's (the barrier certificate stays rps's);
for PMPC change ``create_si_to_uni_mapping`` to ``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 10
iterations = 900
angles = 2 * np.pi * np.arange(1, 2 * N, 2) / (2 * N)
circle = np.vstack((1.0 * np.cos(angles), 0.8 * np.sin(angles)))
initial_conditions = np.vstack((circle, angles + np.pi))
goals = -circle

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
controller = create_si_position_controller(velocity_magnitude_limit=0.15)
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)

for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    dxi = barrier(controller(xi, goals), xi)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

x = r.get_poses()
task_error = float(np.mean(np.hypot(*(x[:2] - goals))))
print(f"mean distance of the robots from the far side: {task_error:.4f} m")
r.step()
r.debug()
