"""The second seed's MarketBasedAllocator.auction, ported faithfully (every robot bids on every
open task every round; the winner moves to its task; at most 100 rounds), except that the cost's
random term (`np.random.uniform(0, 0.5)`, a fresh draw per call) is removed so both sides solve
the same instance. Usage: auction_seed.py INSTANCE.json -> prints JSON {seconds, net_reward, rounds}.
"""
import json
import sys
import time

import numpy as np


class Task:
    def __init__(self, task_id, position, reward):
        self.task_id = task_id
        self.position = position
        self.reward = reward
        self.assigned_robot = -1


class MarketBasedAllocator:
    def __init__(self, num_robots, robot_positions):
        self.num_robots = num_robots
        self.robot_positions = robot_positions
        self.tasks = []

    def add_task(self, task):
        self.tasks.append(task)

    def compute_cost(self, robot_id, task):
        rx, ry = self.robot_positions[robot_id]
        tx, ty = task.position
        return np.sqrt((rx - tx) ** 2 + (ry - ty) ** 2)

    def auction(self):
        for task in self.tasks:
            task.assigned_robot = -1
        assignments = {i: [] for i in range(self.num_robots)}
        unassigned = self.tasks.copy()
        iteration = 0
        net = 0.0
        while unassigned and iteration < 100:
            iteration += 1
            bids = {}
            for robot_id in range(self.num_robots):
                for task in unassigned:
                    cost = self.compute_cost(robot_id, task)
                    bids[(robot_id, task.task_id)] = task.reward - cost
            if not bids:
                break
            max_bid_robot, max_bid_task = max(bids.keys(), key=lambda k: bids[k])
            max_bid_value = bids[(max_bid_robot, max_bid_task)]
            if max_bid_value <= 0:
                break
            for task in unassigned:
                if task.task_id == max_bid_task:
                    task.assigned_robot = max_bid_robot
                    assignments[max_bid_robot].append(task)
                    unassigned.remove(task)
                    break
            net += max_bid_value
            self.robot_positions[max_bid_robot] = task.position
        return assignments, net, iteration


def main():
    inst = json.load(open(sys.argv[1]))
    alloc = MarketBasedAllocator(len(inst["robots"]), [tuple(p) for p in inst["robots"]])
    for j, t in enumerate(inst["tasks"]):
        alloc.add_task(Task(j, tuple(t["position"]), t["reward"]))
    t0 = time.perf_counter()
    assignments, net, rounds = alloc.auction()
    dt = time.perf_counter() - t0
    routes = [[t.task_id for t in assignments[r]] for r in range(len(inst["robots"]))]
    print(json.dumps({"seconds": dt, "net_reward": float(net), "rounds": rounds, "routes": routes}))


if __name__ == "__main__":
    main()
