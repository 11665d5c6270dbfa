"""The peer side of bench/compare_assignment.sh: scipy's linear_sum_assignment on the dense
squared-distance matrix of the same two CSV files. Prints `cost seconds`."""
import sys
import time

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.spatial.distance import cdist

drones = np.loadtxt(sys.argv[1], delimiter=",", skiprows=1)
slots = np.loadtxt(sys.argv[2], delimiter=",", skiprows=1)
t = time.perf_counter()
cost = cdist(slots, drones, "sqeuclidean")  # the matrix is part of the method's cost
rows, cols = linear_sum_assignment(cost)
total = cost[rows, cols].sum()
print(f"{total:.9e} {time.perf_counter() - t:.6f}")
