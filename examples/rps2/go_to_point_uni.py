"""Go to point (unicycle): six robots to random points with rps's heading map.

An rps 2.1 script with its imports swapped for nidmpc's; for PMPC change
``create_si_to_uni_dynamics`` to ``create_pmpc_si_to_uni_dynamics``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_si_barrier_certificate_with_boundary

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.misc import generate_random_poses, generate_random_positions
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_dynamics

N = 6
iterations = 600
np.random.seed(12)
initial_conditions = generate_random_poses(N, spacing=0.6, width=2.6, height=1.6)
goals = generate_random_positions(N, spacing=0.6, width=2.6, height=1.6)

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn = create_si_to_uni_dynamics(linear_velocity_gain=1.0, angular_velocity_limit=np.pi)
controller = create_si_position_controller(velocity_magnitude_limit=0.15)
barrier = create_si_barrier_certificate_with_boundary(safety_radius=0.15)

for _ in range(iterations):
    x = r.get_poses()
    dxi = barrier(controller(x[:2], goals), x[:2])
    r.set_velocities(np.arange(N), si_to_uni_dyn(dxi, x))
    r.step()

x = r.get_poses()
task_error = float(np.mean(np.hypot(*(x[:2] - goals))))
print(f"mean distance of the robots from their goals: {task_error:.4f} m")
r.step()
r.debug()
