"""Data saving: leader-follower with rps's heading map and unicycle barrier, saving every
step's poses and commands to a ``.npy`` file named by ``unique_filename``.

An rps 2.1 script with its imports swapped for nidmpc's (barrier and graph stay rps's); for
PMPC change ``create_si_to_uni_dynamics`` to ``create_pmpc_si_to_uni_dynamics``.
"""

import numpy as np
from rps.utilities.barrier_certificates import create_uni_barrier_certificate_with_boundary
from rps.utilities.graph import lineGL, topological_neighbors

import nidmpc.robotarium.robotarium as robotarium
from nidmpc.robotarium.utilities.controllers import create_si_position_controller
from nidmpc.robotarium.utilities.misc import create_at_position, unique_filename
from nidmpc.robotarium.utilities.transformations import create_si_to_uni_dynamics

N = 4
iterations = 900
initial_conditions = np.array(
    [[-0.9, -0.5, -0.1, 0.3], [0.0, 0.0, 0.0, 0.0], [np.pi, np.pi, np.pi, np.pi]]
)
waypoints = np.array([[-1.0, -1.0, 1.0, 1.0], [0.6, -0.6, -0.6, 0.6]])
spacing = 0.3

r = robotarium.Robotarium(
    number_of_robots=N,
    show_figure=True,
    sim_in_real_time=True,
    initial_conditions=initial_conditions,
)
si_to_uni_dyn = create_si_to_uni_dynamics(linear_velocity_gain=0.8)
leader_controller = create_si_position_controller(velocity_magnitude_limit=0.1)
barrier = create_uni_barrier_certificate_with_boundary()
at_position = create_at_position(position_error=0.05)
L = lineGL(N)
state = 0
poses = np.zeros((iterations, 3, N))
commands = np.zeros((iterations, 2, N))

for k in range(iterations):
    x = r.get_poses()
    dxi = np.zeros((2, N))
    for i in range(1, N):
        for j in topological_neighbors(L, i):
            offset = x[:2, j] - x[:2, i]
            dxi[:, i] += (np.sum(offset**2) - spacing**2) * offset * 3.0
    if at_position(x[:2, :1], waypoints[:, state : state + 1])[0]:
        state = (state + 1) % waypoints.shape[1]
    dxi[:, :1] = leader_controller(x[:2, :1], waypoints[:, state : state + 1])
    norms = np.hypot(*dxi)
    dxi[:, norms > 0.15] *= 0.15 / norms[norms > 0.15]
    dxu = barrier(si_to_uni_dyn(dxi, x), x)
    r.set_velocities(np.arange(N), dxu)
    poses[k], commands[k] = x, dxu
    r.step()

file_name = unique_filename("leader_follower_data")
np.save(file_name, {"poses": poses, "commands": commands})
gaps = np.hypot(*(poses[-300:, :2, 1:] - poses[-300:, :2, :-1]).transpose(1, 0, 2)) - spacing
task_error = float(np.sqrt(np.mean(gaps**2)))
print(
    f"saved {file_name}; RMS error of the followers' gaps over the last 300 steps: {task_error:.4f} m"
)
x = r.get_poses()
r.step()
r.debug()
