"""Writes a five-formation show for N drones (ground grid → sphere → box → filled rectangle →
sphere → larger sphere), sized so formations keep ~1.6 m spacing, for bench/scale.sh."""
import math
import sys

n = int(sys.argv[1])
r = math.sqrt(n * 3.2 / (4 * math.pi))          # sphere area per drone ≈ 3.2 m²
box = math.sqrt(n * 3.2 / 6)                     # cube side for the same density
w = math.sqrt(n * 3.2 * 2)                       # rectangle w × w/2
ceiling = 60 + 2.6 * r + 40
fence = max(r, box, w) * 2.2 + 50
print(f"""version = 1
name = "scale {n}"
drones = {n}
[start]
kind = "grid"
spacing = 2.3
[limits]
min_separation = 1.5
max_speed_horizontal = 10.0
max_speed_vertical = 3.0
max_acceleration = 4.0
altitude_floor = 10.0
altitude_ceiling = {ceiling:.1f}
geofence = {{ min = [-{fence:.1f}, -{fence:.1f}, 0.0], max = [{fence:.1f}, {fence:.1f}, {ceiling:.1f}] }}
[[formations]]
name = "sphere"
pattern = {{ kind = "sphere", radius = {r:.3f} }}
placement = {{ centre = [0.0, 0.0, {30 + 1.3 * r:.2f}] }}
transition = "auto"
hold = 5.0
[[formations]]
name = "box"
pattern = {{ kind = "cube", size = {box:.3f} }}
placement = {{ centre = [0.0, 0.0, {30 + 1.3 * r:.2f}], yaw_deg = 20.0 }}
transition = "auto"
hold = 5.0
[[formations]]
name = "panel"
pattern = {{ kind = "rectangle", width = {w:.3f}, height = {w / 2:.3f}, fill = true }}
placement = {{ centre = [0.0, 0.0, {30 + 1.3 * r:.2f}] }}
transition = "auto"
hold = 5.0
[[formations]]
name = "sphere again"
pattern = {{ kind = "sphere", radius = {r:.3f} }}
placement = {{ centre = [0.0, 0.0, {30 + 1.3 * r:.2f}] }}
transition = "auto"
hold = 5.0
[[formations]]
name = "big sphere"
pattern = {{ kind = "sphere", radius = {r * 1.2:.3f} }}
placement = {{ centre = [0.0, 0.0, {30 + 1.3 * r:.2f}] }}
transition = "auto"
hold = 5.0
""")
