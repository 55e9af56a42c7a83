"""State estimation by dead reckoning: three robots drive to points under rps's SI barrier
while each integrates its pose from its wheel encoders (rps 2.1's noisy encoder model), as rps
2.1's dead-reckoning example does; the estimate's drift is reported beside the task error.

An rps 2.1 script with its imports swapped for nidmpc's; for PMPC change
``create_si_to_uni_mapping`` to ``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 3
iterations = 600
np.random.seed(16)
initial_conditions = np.array([[-1.0, -1.0, -1.0], [-0.6, 0.0, 0.6], [np.pi / 2, 0.0, -np.pi / 2]])
goals = np.array([[1.0, 0.9, 1.0], [-0.5, 0.0, 0.5]])

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
controller = create_si_position_controller(velocity_magnitude_limit=0.15)
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)
radians_per_count = 2 * np.pi / (r.ENCODER_COUNTS_PER_REVOLUTION * r.MOTOR_GEAR_RATIO)
estimate = initial_conditions.copy()
previous = r.get_encoders()

for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    dxi = barrier(controller(xi, goals), xi)
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()
    counts = r.get_encoders()
    left, right = (counts - previous) * radians_per_count * r.WHEEL_RADIUS
    previous = counts
    forward, turn = 0.5 * (left + right), (right - left) / r.BASE_LENGTH
    estimate[0] += forward * np.cos(estimate[2])
    estimate[1] += forward * np.sin(estimate[2])
    estimate[2] += turn

x = r.get_poses()
task_error = float(np.mean(np.hypot(*(x[:2] - goals))))
drift = float(np.mean(np.hypot(*(x[:2] - estimate[:2]))))
print(f"mean distance from the goals: {task_error:.4f} m (estimate off by {drift:.4f} m)")
r.step()
r.debug()
