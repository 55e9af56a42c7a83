"""Distance sensors: four robots cross a wall to their goals, steered away from whatever their
seven distance sensors see within 0.25 m, rps's SI barrier on the NID points.

An rps 2.1 script with its imports swapped for nidmpc's; for PMPC change
``create_si_to_uni_mapping`` to ``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 4
iterations = 900
np.random.seed(17)
initial_conditions = np.array(
    [[-1.2, -1.2, -0.8, -0.8], [-0.4, 0.4, -0.2, 0.2], [0.0, 0.0, 0.0, 0.0]]
)
goals = np.array([[1.2, 1.2, 0.8, 0.8], [0.4, -0.4, 0.2, -0.2]])
obstacles = np.array([[[0.0, -0.35], [0.0, 0.35]]])

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
    use_distance_sensors=True,
    obstacles=obstacles,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
controller = create_si_position_controller(velocity_magnitude_limit=0.15)
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)
closest = []

for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    dxi = controller(xi, goals)
    ends = r.get_distance_endpoints()
    readings = r.get_distances()
    for i in range(N):
        near = (readings[:, i] >= 0) & (readings[:, i] < 0.25)
        for j in np.flatnonzero(near):
            away = x[:2, i] - ends[:, j, i]
            dxi[:, i] += 0.05 * away / max(np.hypot(*away), 1e-3) ** 2 * 0.05
    norms = np.hypot(*dxi)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxi = barrier(dxi, xi)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

x = r.get_poses()
task_error = float(np.mean(np.hypot(*(x[:2] - goals))))
print(f"mean distance of the robots from their goals: {task_error:.4f} m")
r.step()
r.debug()
