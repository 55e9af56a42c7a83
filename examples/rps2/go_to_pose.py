"""Go to pose, with plotting: drive each NID point to its goal, then turn to the goal heading.

Draws the goals when the figure is shown (the plotting examples' topic). An rps 2.1 script with
its imports swapped for nidmpc's; for PMPC change ``create_si_to_uni_mapping`` to
``create_pmpc_si_to_uni_mapping``.
"""

import numpy as np

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.misc import create_at_position, generate_random_poses
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_mapping

N = 4
iterations = 600
np.random.seed(13)
initial_conditions = generate_random_poses(N, spacing=0.7, width=2.6, height=1.6)
goals = generate_random_poses(N, spacing=0.7, width=2.6, height=1.6)

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn, uni_to_si_states = create_si_to_uni_mapping()
controller = create_si_position_controller(velocity_magnitude_limit=0.15)
at_position = create_at_position(position_error=0.01)
if r.show_figure:
    for i in range(N):
        r._axes_handle.plot(
            goals[0, i], goals[1, i], "x", color=r.robot_colormap()(i), markersize=12
        )

rotating = np.zeros(N, dtype=bool)
for _ in range(iterations):
    x = r.get_poses()
    xi = uni_to_si_states(x)
    rotating |= at_position(xi, goals[:2])[1]
    dxu = si_to_uni_dyn(controller(xi, goals[:2]), x)
    turn = np.arctan2(np.sin(goals[2] - x[2]), np.cos(goals[2] - x[2]))
    dxu[:, rotating] = np.vstack((np.zeros(N), np.clip(2.0 * turn, -2.0, 2.0)))[:, rotating]
    r.set_velocities(np.arange(N), dxu)
    r.step()

x = r.get_poses()
turn = np.arctan2(np.sin(goals[2] - x[2]), np.cos(goals[2] - x[2]))
task_error = float(np.mean(np.hypot(*(x[:2] - goals[:2]))) + 0.1 * np.mean(np.abs(turn)))
print(f"mean position error + 0.1 m/rad x heading error: {task_error:.4f} m")
r.step()
r.debug()
