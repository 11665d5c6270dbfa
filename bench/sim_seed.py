"""A faithful port of the seed's simulator (DroneSwarmSimulator and PIDController in
../shared/seeds/000_6f87649381cb2f49.txt): a Python loop over drones, one PID object per
drone, acceleration clipped to 5 m/s², speed limited to 10 m/s, dt = 0.01 s, history kept.
Same scenario as `sim_bench N STEPS seed`: grid slots 3 m apart at 20 m, each drone 1 m off.

Usage: sim_seed.py N STEPS      Prints `drone_steps_per_s`."""
import sys
import time

import numpy as np


class PIDController:
    def __init__(self, kp, ki, kd, dt=0.01):
        self.kp, self.ki, self.kd, self.dt = kp, ki, kd, dt
        self.error_sum = np.zeros(3)
        self.last_error = np.zeros(3)

    def update(self, setpoint, current):
        error = setpoint - current
        p_term = self.kp * error
        self.error_sum += error * self.dt
        i_term = self.ki * self.error_sum
        error_diff = (error - self.last_error) / self.dt
        d_term = self.kd * error_diff
        self.last_error = error
        return p_term + i_term + d_term


class DroneSwarmSimulator:
    def __init__(self, num_drones, dt=0.01):
        self.num_drones = num_drones
        self.dt = dt
        self.positions = np.zeros((num_drones, 3))
        self.velocities = np.zeros((num_drones, 3))
        self.accelerations = np.zeros((num_drones, 3))
        self.target_positions = np.zeros((num_drones, 3))
        self.controllers = [
            PIDController(kp=np.array([2.0, 2.0, 2.0]), ki=np.array([0.1, 0.1, 0.1]),
                          kd=np.array([1.0, 1.0, 1.0]), dt=dt)
            for _ in range(num_drones)
        ]
        self.position_history = []

    def update(self):
        for i in range(self.num_drones):
            control_input = self.controllers[i].update(self.target_positions[i], self.positions[i])
            max_acc = 5.0
            control_input = np.clip(control_input, -max_acc, max_acc)
            self.accelerations[i] = control_input
            self.velocities[i] += self.accelerations[i] * self.dt
            max_vel = 10.0
            vel_norm = np.linalg.norm(self.velocities[i])
            if vel_norm > max_vel:
                self.velocities[i] = self.velocities[i] / vel_norm * max_vel
            self.positions[i] += self.velocities[i] * self.dt
        self.position_history.append(self.positions.copy())


def main():
    n, steps = int(sys.argv[1]), int(sys.argv[2])
    sim = DroneSwarmSimulator(n)
    side = int(np.ceil(np.sqrt(n)))
    for i in range(n):
        slot = np.array([(i % side) * 3.0, (i // side) * 3.0, 20.0])
        sim.target_positions[i] = slot
        sim.positions[i] = slot + np.array([np.sin(i * 0.7), np.cos(i * 1.3), 0.5 * np.sin(i * 0.3)])
    t0 = time.perf_counter()
    for _ in range(steps):
        sim.update()
    secs = time.perf_counter() - t0
    print(f"{n * steps / secs:.1f}")


main()
