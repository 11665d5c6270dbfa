"""A fake fleet of MAVLink vehicles on pymavlink, for aeroswarm's tests (loopback only).

Each vehicle listens on its own UDP port on 127.0.0.1, answers HEARTBEAT, mode and arm
commands with COMMAND_ACK, follows SET_POSITION_TARGET_LOCAL_NED (position, then velocity
integrated between set-points), lands on MAV_CMD_NAV_LAND, reports LOCAL_POSITION_NED at 10 Hz
(or, for the --global vehicles, only GLOBAL_POSITION_INT placed at --origin, like a GPS-only
autopilot) and HEARTBEAT at 1 Hz (PX4 custom mode, armed flag), and takes missions with the
mission protocol (count, request, item, ack).

With --autopilot ardupilot the vehicles are ArduCopters: HEARTBEAT names ArduPilot with the
Copter mode number (GUIDED = 4) as custom mode, and, as ArduCopter documents for GUIDED
(ardupilot.org/dev/docs/copter-commands-in-guided-mode.html: "the vehicle must be armed and
taken off ... before it will accept position targets"), position targets are ignored until an
armed vehicle in GUIDED has taken off with MAV_CMD_NAV_TAKEOFF, which is refused
(MAV_RESULT_FAILED) unless armed in GUIDED.

Usage: fake_vehicle.py --ports 14600-14619 --log LOG.json [--silent DRONE:SECONDS] [--duration S]
       [--global 3,12 --origin LAT,LON,ALT] [--per-port K] [--autopilot px4|ardupilot]
With --per-port K every port carries K vehicles, system ids 1..K (a fleet file's link); vehicles
are numbered port by port.
Runs until --duration or SIGTERM, then writes the log: per vehicle, the set-points, commands and
mission items it received, and the positions it reported.
"""
import argparse
import json
import math
import signal
import sys
import time

from pymavlink import mavutil

POS_IGNORE = 0b111  # x, y, z ignore bits of POSITION_TARGET_TYPEMASK
VEL_IGNORE = 0b111000


A = 6378137.0
F = 1 / 298.257223563
E2 = F * (2 - F)


def ned_to_geodetic(ned, lat0, lon0, alt0):
    """A local NED offset at a WGS-84 origin as (lat, lon, height): through ECEF, exactly."""
    e, n, u = ned[1], ned[0], -ned[2]
    la, lo = math.radians(lat0), math.radians(lon0)
    N = A / math.sqrt(1 - E2 * math.sin(la) ** 2)
    x0 = (N + alt0) * math.cos(la) * math.cos(lo)
    y0 = (N + alt0) * math.cos(la) * math.sin(lo)
    z0 = (N * (1 - E2) + alt0) * math.sin(la)
    x = x0 - math.sin(lo) * e - math.sin(la) * math.cos(lo) * n + math.cos(la) * math.cos(lo) * u
    y = y0 + math.cos(lo) * e - math.sin(la) * math.sin(lo) * n + math.cos(la) * math.sin(lo) * u
    z = z0 + math.cos(la) * n + math.sin(la) * u
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1 - E2))
    h = 0.0
    for _ in range(10):
        Nl = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - Nl
        lat = math.atan2(z, p * (1 - E2 * Nl / (Nl + h)))
    return math.degrees(lat), math.degrees(lon), h


class Vehicle:
    def __init__(self, conn, port, sysid, ardupilot=False):
        self.ardupilot = ardupilot
        self.first_setpoint = None
        self.refused_modes = 0
        self.taken_off = False
        self.ignored_setpoints = 0
        self.port = port
        self.sysid = sysid
        self.conn = conn
        self.pos = [0.0, 0.0, 0.0]
        self.vel = [0.0, 0.0, 0.0]
        self.mode = 0
        self.armed = False
        self.landing = False
        self.setpoints = []
        self.commands = []
        self.reported = []
        self.mission_count = None
        self.mission = []
        self.mission_acked = False

    def mav(self):
        """The link's sender, speaking as this vehicle."""
        self.conn.mav.srcSystem = self.sysid
        return self.conn.mav

    def handle(self, msg, now):
        t = msg.get_type()
        m = self.mav()
        if t == "SET_POSITION_TARGET_LOCAL_NED":
            if self.ardupilot and not (self.mode == 4 and self.armed and self.taken_off):
                self.ignored_setpoints += 1
                return
            if self.first_setpoint is None:
                self.first_setpoint = now
            if not msg.type_mask & POS_IGNORE:
                self.pos = [msg.x, msg.y, msg.z]
            self.vel = [0.0, 0.0, 0.0] if msg.type_mask & VEL_IGNORE else [msg.vx, msg.vy, msg.vz]
            self.setpoints.append({"wall": now, "ned": [msg.x, msg.y, msg.z],
                                   "vel": [msg.vx, msg.vy, msg.vz], "acc": [msg.afx, msg.afy, msg.afz],
                                   "type_mask": msg.type_mask, "frame": msg.coordinate_frame})
        elif t == "COMMAND_LONG":
            self.commands.append({"wall": now, "command": msg.command,
                                  "params": [msg.param1, msg.param2, msg.param3], "param7": msg.param7})
            if msg.command == mavutil.mavlink.MAV_CMD_DO_SET_MODE:
                # PX4 enters offboard (main mode 6) only after set-points have streamed for more
                # than a second (docs.px4.io, Offboard Mode); a switch before is refused.
                streamed = self.first_setpoint is not None and now - self.first_setpoint > 1.0
                if not self.ardupilot and int(msg.param2) == 6 and not streamed:
                    self.refused_modes += 1
                    m.command_ack_send(msg.command, mavutil.mavlink.MAV_RESULT_DENIED)
                    return
                self.mode = int(msg.param2)
            elif msg.command == mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 > 0.5
            elif msg.command == mavutil.mavlink.MAV_CMD_NAV_LAND:
                self.landing = True
            elif msg.command == mavutil.mavlink.MAV_CMD_NAV_TAKEOFF and self.ardupilot:
                if not (self.mode == 4 and self.armed):
                    m.command_ack_send(msg.command, mavutil.mavlink.MAV_RESULT_FAILED)
                    return
                self.taken_off = True
                self.pos = [self.pos[0], self.pos[1], -msg.param7]
            m.command_ack_send(msg.command, mavutil.mavlink.MAV_RESULT_ACCEPTED)
        elif t == "MISSION_COUNT":
            self.mission_count = msg.count
            self.mission = []
            m.mission_request_int_send(255, 190, 0)
        elif t == "MISSION_ITEM_INT":
            if self.mission_count is None or msg.seq != len(self.mission):
                return
            self.mission.append({"seq": msg.seq, "lat": msg.x / 1e7, "lon": msg.y / 1e7, "alt": msg.z,
                                 "hold": msg.param1, "command": msg.command, "frame": msg.frame})
            if len(self.mission) < self.mission_count:
                m.mission_request_int_send(255, 190, len(self.mission))
            else:
                m.mission_ack_send(255, 190, mavutil.mavlink.MAV_MISSION_ACCEPTED)
                self.mission_acked = True

    def log(self):
        return {"port": self.port, "system_id": self.sysid, "mode": self.mode, "armed": self.armed, "landing": self.landing,
                "taken_off": self.taken_off, "ignored_setpoints": self.ignored_setpoints,
                "refused_modes": self.refused_modes,
                "setpoints": self.setpoints, "commands": self.commands, "reported": self.reported,
                "mission": self.mission, "mission_acked": self.mission_acked}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ports", required=True)
    ap.add_argument("--log", required=True)
    ap.add_argument("--silent", default=None, help="DRONE:SECONDS after the first set-point")
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--global", dest="gps", default="", help="vehicles that report GLOBAL_POSITION_INT only")
    ap.add_argument("--origin", default=None, help="LAT,LON,ALT of the show's origin (for --global)")
    ap.add_argument("--per-port", type=int, default=1, help="vehicles per port (system ids 1..K)")
    ap.add_argument("--autopilot", default="px4", choices=["px4", "ardupilot"])
    a = ap.parse_args()
    gps = {int(x) for x in a.gps.split(",") if x}
    origin = [float(x) for x in a.origin.split(",")] if a.origin else None
    lo, hi = (int(x) for x in a.ports.split("-"))
    conns = {p: mavutil.mavlink_connection(f"udpin:127.0.0.1:{p}", source_system=1, source_component=1)
             for p in range(lo, hi + 1)}
    ardu = a.autopilot == "ardupilot"
    fleet = [Vehicle(conns[p], p, s, ardu) for p in range(lo, hi + 1) for s in range(1, a.per_port + 1)]
    by_target = {(v.port, v.sysid): v for v in fleet}
    silent = None
    if a.silent:
        d, s = a.silent.split(":")
        silent = (int(d), float(s))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    start = time.time()
    first_sp = None
    station_beats = {}
    last_tick = 0.0
    last_beat = 0.0
    print("ready", flush=True)
    while not stop and time.time() - start < a.duration:
        now = time.time() - start
        busy = False
        for port, conn in conns.items():
            msg = conn.recv_match(blocking=False)
            while msg is not None:
                busy = True
                # Messages for a vehicle name it as their target; the station's heartbeats do not
                # (one reaches every vehicle on the link): counted per link.
                if msg.get_type() == "HEARTBEAT":
                    station_beats[port] = station_beats.get(port, 0) + 1
                v = by_target.get((port, getattr(msg, "target_system", None)))
                if v is not None:
                    v.handle(msg, now)
                    if first_sp is None and v.setpoints:
                        first_sp = now
                msg = conn.recv_match(blocking=False)
        if now - last_tick >= 0.1:
            dt = now - last_tick
            last_tick = now
            beat = now - last_beat >= 1.0
            if beat:
                last_beat = now
            for i, v in enumerate(fleet):
                if v.landing:
                    v.vel = [0.0, 0.0, 1.0]
                v.pos = [p + q * dt for p, q in zip(v.pos, v.vel)]
                quiet = silent is not None and i == silent[0] and first_sp is not None and now - first_sp > silent[1]
                if quiet or v.conn.mav is None:
                    continue
                # Reply only once the ground station has been heard (udpin needs its address).
                if not (v.setpoints or v.commands or v.mission_count is not None):
                    continue
                if i in gps:
                    lat, lon, h = ned_to_geodetic(v.pos, *origin)
                    # alt is MSL, here with a 40 m geoid/baro offset that relative_alt does not have.
                    v.mav().global_position_int_send(
                        int(now * 1000), round(lat * 1e7), round(lon * 1e7), round((h + 40.0) * 1000),
                        round((h - origin[2]) * 1000), *(round(x * 100) for x in v.vel), 65535)
                else:
                    v.mav().local_position_ned_send(int(now * 1000), *v.pos, *v.vel)
                v.reported.append({"wall": now, "ned": list(v.pos)})
                if beat:
                    flags = mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                    if v.armed:
                        flags |= mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
                    # PX4 puts its main mode in bits 16-23 of custom_mode; ArduCopter sends its
                    # mode number as it is.
                    if v.ardupilot:
                        v.mav().heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                               mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, v.mode, 4)
                    else:
                        v.mav().heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR,
                                               mavutil.mavlink.MAV_AUTOPILOT_PX4, flags, v.mode << 16, 4)
        if not busy:
            time.sleep(0.002)
    with open(a.log, "w") as f:
        json.dump([dict(v.log(), station_heartbeats=station_beats.get(v.port, 0), run_s=time.time() - start)
                   for v in fleet], f)


if __name__ == "__main__":
    sys.exit(main())
