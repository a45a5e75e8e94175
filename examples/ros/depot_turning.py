#!/usr/bin/env python3
"""A robot turning in place on nav2's depot map, relocalized by fdml_node (README, "ROS 1").

Start a roscore and the node first, then run this script:

    roscore -p 11311 &
    build/bin/fdml_node _mode:=turn _beams:=8 _turn_step:=0.6 _clearance:=0.25 &  # installed: rosrun fdml fdml_node ...
    PYTHONPATH=build/python /usr/bin/python3 examples/ros/depot_turning.py --trials 10

Each trial puts a simulated robot at a random pose of the map and turns it in place at --rate rad/s.
The script publishes what a robot and map_server would: the map (latched /map), odom -> base_link on
/tf and a laser's /scan (72 beams swept over 0.1 s, the laser on the base's axis). It calls
/fdml_node/global_localization and reports whether ~hypotheses held the truth (a pose within 0.1 m and
0.1 rad) and whether one of ~hypothesis_boxes holds it, how long after the call the answer came, and
how far a unique answer was from the truth. The scans come from a world that the grid's meaning
allows (fdml.occupancy_world): its free pixels grown by 0, 1/4, 1/2 or 3/4 pixel into the occupied ones,
in turn from trial to trial, no occupied pixel cleared whole.
"""
import argparse
import math
import os
import random
import sys
import threading
import time

import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
MAP_CANDIDATES = [os.path.join(HERE, "..", "..", "data", "maps", "ros", "depot.yaml"),
                  "/usr/share/fdml/maps/ros/depot.yaml"]


def occupancy_grid(yaml_path):
    """The map as map_server publishes it: trinary 0 / 100 / -1, row 0 at the origin."""
    from nav_msgs.msg import OccupancyGrid
    meta = yaml.safe_load(open(yaml_path))
    raw = open(os.path.join(os.path.dirname(yaml_path), meta["image"]), "rb").read()
    fields, pos = [], 0
    while len(fields) < 4:  # P5 header: magic, width, height, maxval, with comments
        while raw[pos:pos + 1].isspace():
            pos += 1
        if raw[pos:pos + 1] == b"#":
            pos = raw.index(b"\n", pos) + 1
            continue
        end = pos
        while not raw[end:end + 1].isspace():
            end += 1
        fields.append(raw[pos:end])
        pos = end
    if fields[0] != b"P5":
        raise ValueError(yaml_path + ": the image is not a binary PGM (P5)")
    w, h = int(fields[1]), int(fields[2])
    pixels = raw[pos + 1:pos + 1 + w * h]
    g = OccupancyGrid()
    g.header.frame_id = "map"
    g.info.width, g.info.height, g.info.resolution = w, h, meta["resolution"]
    g.info.origin.position.x, g.info.origin.position.y = meta["origin"][0], meta["origin"][1]
    g.info.origin.orientation.w = 1.0
    data = []
    for row in range(h - 1, -1, -1):
        for col in range(w):
            occ = (255 - pixels[row * w + col]) / 255.0
            data.append(100 if occ > meta["occupied_thresh"] else 0 if occ < meta["free_thresh"] else -1)
    g.data = data
    return g


def transform(stamp, parent, child, pose):
    from geometry_msgs.msg import TransformStamped
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y = pose[0], pose[1]
    t.transform.rotation.z, t.transform.rotation.w = math.sin(pose[2] / 2), math.cos(pose[2] / 2)
    return t


def yaw(q):
    return 2 * math.atan2(q.z, q.w)


def angle_between(a, b):
    return math.atan2(math.sin(a - b), math.cos(a - b))


class TurningRobot:
    """Publishes /tf_static (base_link -> laser, the `mount`), /tf (odom -> base_link) and /scan
    (`beams` beams around the laser, ranges from `world`) of a base turning in place at `rate` rad/s.
    Each scan sweeps its beams in order over `sweep` seconds while the base turns (time_increment), as a
    spinning scanner does, and is published when its last beam is in."""

    def __init__(self, rospy, fdml, world, base0, rate, odom_frame=(1.0, -0.5, 0.3), mount=(0, 0, 0), beams=72,
                 sweep=0.1):
        from sensor_msgs.msg import LaserScan
        from tf2_msgs.msg import TFMessage
        self.rospy, self.fdml, self.world, self.LaserScan, self.TFMessage = rospy, fdml, world, LaserScan, TFMessage
        self.base0, self.rate, self.odom_frame, self.mount, self.beams = base0, rate, odom_frame, mount, beams
        self.sweep = sweep
        self.tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=50)
        self.static_pub = rospy.Publisher("/tf_static", TFMessage, queue_size=1, latch=True)
        self.scan_pub = rospy.Publisher("/scan", LaserScan, queue_size=5)
        self.static_pub.publish(TFMessage([transform(rospy.Time.now(), "base_link", "laser", mount)]))
        self.t0 = time.time()
        self.first_tf = None
        self.running = True
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def base_at(self, t):
        return self.fdml.compose(self.base0, (0, 0, self.rate * (t - self.t0)))

    def loop(self):
        while self.running and not self.rospy.is_shutdown():
            now = time.time()
            stamp = self.rospy.Time.from_sec(now)
            base = self.base_at(now)
            self.tf_pub.publish(self.TFMessage([transform(stamp, "odom", "base_link",
                                                          self.fdml.between(self.odom_frame, base))]))
            self.first_tf = self.first_tf or now
            s = self.LaserScan()
            began = now - self.sweep
            s.header.stamp, s.header.frame_id = self.rospy.Time.from_sec(began), "laser"
            s.angle_min, s.angle_increment, s.range_min, s.range_max = -math.pi, 2 * math.pi / self.beams, 0.05, 30.0
            s.angle_max = s.angle_min + (self.beams - 1) * s.angle_increment
            s.time_increment, s.scan_time = self.sweep / self.beams, self.sweep
            s.ranges = []
            for i in range(self.beams):
                sensor = self.fdml.compose(self.base_at(began + i * s.time_increment), self.mount)
                s.ranges.append(self.world.h(sensor[0], sensor[1], sensor[2] + s.angle_min + i * s.angle_increment))
            if began >= self.first_tf:  # odometry covers the whole sweep
                self.scan_pub.publish(s)
            time.sleep(0.05)

    def stop(self):
        self.running = False
        self.thread.join()


class RayWorld:
    """h(x, y, theta) on a workspace through a Localizer's ray index (Workspace.h builds one per call)."""

    def __init__(self, fdml, workspace):
        self.workspace, self.h = workspace, fdml.Localizer(workspace).predict


def clear_of_occupied(grid, x, y, clearance):
    """Whether (x, y) is at least `clearance` from every point of every occupied cell of the message."""
    res, ox, oy = grid.info.resolution, grid.info.origin.position.x, grid.info.origin.position.y
    w, h = grid.info.width, grid.info.height
    u, v = (x - ox) / res, (y - oy) / res  # in cells
    r = int(math.ceil(clearance / res)) + 1
    for row in range(max(0, int(v) - r), min(h, int(v) + r + 1)):
        for col in range(max(0, int(u) - r), min(w, int(u) + r + 1)):
            if grid.data[row * w + col] == 100:
                dx, dy = max(col - u, 0, u - col - 1), max(row - v, 0, v - row - 1)
                if math.hypot(dx, dy) * res < clearance:
                    return False
    return True


def in_box(pose, row):
    """Whether the pose lies in a row of ~hypothesis_boxes: x, y and θ ranges (θ max may pass π)."""
    x0, x1, y0, y1, t0, t1 = row
    return x0 <= pose[0] <= x1 and y0 <= pose[1] <= y1 and (pose[2] - t0) % (2 * math.pi) <= t1 - t0


def random_pose(nominal, rng, clearance, grid):
    """A pose of the nominal world (a RayWorld) whose position is `clearance` from its walls and from every
    occupied cell, and so from every wall of every world the grid allows."""
    xmin, xmax, ymin, ymax = nominal.workspace.bbox
    while True:
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        if (nominal.workspace.contains(x, y) and min(nominal.h(x, y, k * math.pi / 32) for k in range(64)) >= clearance
                and clear_of_occupied(grid, x, y, clearance)):
            return (x, y, rng.uniform(-math.pi, math.pi))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--map", default=next((p for p in MAP_CANDIDATES if os.path.exists(p)), MAP_CANDIDATES[0]))
    ap.add_argument("--node", default="/fdml_node", help="the node's name")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--rate", type=float, default=0.5, help="turn rate, rad/s")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--first", type=int, default=1, help="the first trial to run (the poses of earlier ones are drawn, not run)")
    ap.add_argument("--clearance", type=float, default=0.3,
                    help="least distance to a wall and to every occupied cell, m (the node's ~clearance may be as large)")
    args = ap.parse_args()

    import fdml
    import rospy
    from geometry_msgs.msg import PoseArray
    from nav_msgs.msg import OccupancyGrid
    from std_msgs.msg import Float64MultiArray, String
    from std_srvs.srv import Trigger

    nominal = RayWorld(fdml, fdml.Localizer(args.map).workspace)
    rospy.init_node("depot_turning", anonymous=True, disable_signals=True)
    latest = {}
    rospy.Subscriber(args.node + "/hypotheses", PoseArray, lambda m: latest.__setitem__("hyps", m))
    rospy.Subscriber(args.node + "/status", String, lambda m: latest.__setitem__("status", m.data))
    rospy.Subscriber(args.node + "/hypothesis_boxes", Float64MultiArray, lambda m: latest.__setitem__("boxes", m))
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    grid = occupancy_grid(args.map)
    map_pub.publish(grid)
    deadline = time.time() + 60
    while not latest.get("status", "").startswith("map "):
        if time.time() > deadline:
            sys.exit("no 'map ...' on %s/status within 60 s: is fdml_node running?" % args.node)
        time.sleep(0.1)
    rospy.wait_for_service(args.node + "/global_localization", timeout=30)
    service = rospy.ServiceProxy(args.node + "/global_localization", Trigger)

    rng = random.Random(args.seed)
    held = boxed = unique = 0
    for trial in range(args.trials):
        truth0 = random_pose(nominal, rng, args.clearance, grid)
        if trial + 1 < args.first:
            continue
        quarters = trial % 4
        world = RayWorld(fdml, fdml.occupancy_world(args.map, quarters, truth0[0], truth0[1]))
        robot = TurningRobot(rospy, fdml, world, truth0, args.rate)
        time.sleep(0.3)  # tf and scans flowing before the call
        latest.pop("hyps", None)
        latest.pop("boxes", None)
        called = time.time()
        try:
            reply = service()
        finally:
            answered = time.time()
            robot.stop()
        while ("hyps" not in latest or "boxes" not in latest) and time.time() < answered + 10:
            time.sleep(0.05)
        hyps = latest.get("hyps")
        if not reply.success or hyps is None:
            print("trial %d: failed: %s" % (trial + 1, reply.message))
            continue
        # The hypotheses are the base at the latest reading, the PoseArray's stamp.
        truth = robot.base_at(hyps.header.stamp.to_sec())
        errors = [(math.hypot(p.position.x - truth[0], p.position.y - truth[1]),
                   abs(angle_between(yaw(p.orientation), truth[2]))) for p in hyps.poses]
        holds = any(dxy <= 0.1 and dth <= 0.1 for dxy, dth in errors)
        held += holds
        data = latest["boxes"].data if "boxes" in latest else []
        in_a_box = any(in_box(truth, data[6 * i:6 * i + 6]) for i in range(len(data) // 6))
        boxed += in_a_box
        line = "trial %d: faces %d/4 pixel inside, truth (%.2f, %.2f, %+.2f), %d hypotheses, truth %s, %s, answer %.1f s after the call" % (
            trial + 1, quarters, truth[0], truth[1], angle_between(truth[2], 0), len(hyps.poses), "held" if holds else "NOT held",
            "in a certified box" if in_a_box else "in NO certified box", answered - called)
        if not holds:
            nearest = min(range(len(errors)), key=lambda k: errors[k][0])
            line += "; nearest hypothesis %.3f m, %.3f rad off (%s)" % (errors[nearest] + (latest.get("status", ""),))
        if len(hyps.poses) == 1:
            unique += 1
            line += ", unique: %.3f m, %.3f rad off" % errors[0]
        print(line, flush=True)
    ran = args.trials - args.first + 1
    print("%d of %d trials had a hypothesis within 0.1 m and 0.1 rad of the truth, %d the truth in a certified box, "
          "%d unique (one turn at %.2f rad/s takes %.1f s)" % (
        held, ran, boxed, unique, args.rate, 2 * math.pi / args.rate))
    rospy.signal_shutdown("done")
    return 0 if held == ran and boxed == ran else 1


if __name__ == "__main__":
    sys.exit(main())
