"""`fdml localize --bag`: bags written here with rosbag's own writer (scans from the lab polygon,
odometry in /tf or on an Odometry topic, a laser mounted off the base's axis), read back by the
command line, whose base hypotheses must hold the true base pose."""
import json
import math
import os
import subprocess

import pytest
import rosbag
import rospy
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import LaserScan
from tf2_msgs.msg import TFMessage

import fdml

CLI = os.environ["FDML_CLI"]
DATA = os.environ["FDML_MAPS"]
LAB = fdml.Workspace.load(os.path.join(DATA, "lab_lidar.poly"))
MOUNT = (0.12, -0.05, 0.3)  # base_link -> laser


def quaternion(theta):
    return 0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2)


def transform(stamp, parent, child, pose):
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y = pose[0], pose[1]
    (t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z, t.transform.rotation.w) = quaternion(pose[2])
    return t


def scan(stamp, sensor, beams=360, range_max=30.0):
    s = LaserScan()
    s.header.stamp, s.header.frame_id = stamp, "laser"
    s.angle_min, s.angle_increment = -math.pi, 2 * math.pi / beams
    s.angle_max = s.angle_min + (beams - 1) * s.angle_increment
    s.range_min, s.range_max = 0.05, range_max
    s.ranges = []
    for i in range(beams):
        d = LAB.h(sensor[0], sensor[1], sensor[2] + s.angle_min + i * s.angle_increment)
        s.ranges.append(d if math.isfinite(d) and d <= range_max else math.inf)
    return s


def write_bag(path, odom_frame_pose, base_poses, odom_topic=None, nan_every=0):
    """base_poses: the base in the map, one scan each 0.1 s; odometry = odom_frame_pose^-1 * base."""
    with rosbag.Bag(path, "w") as bag:
        t0 = rospy.Time(100)
        bag.write("/tf_static", TFMessage([transform(t0, "base_link", "laser", MOUNT)]), t0)
        for i, base in enumerate(base_poses):
            t = t0 + rospy.Duration(0.1 * i)
            odom = fdml.between(odom_frame_pose, base)
            if odom_topic:
                o = Odometry()
                o.header.stamp, o.header.frame_id, o.child_frame_id = t, "odom", "base_link"
                o.pose.pose.position.x, o.pose.pose.position.y = odom[0], odom[1]
                q = quaternion(odom[2])
                (o.pose.pose.orientation.x, o.pose.pose.orientation.y, o.pose.pose.orientation.z, o.pose.pose.orientation.w) = q
                bag.write(odom_topic, o, t)
            else:
                bag.write("/tf", TFMessage([transform(t, "odom", "base_link", odom)]), t)
            s = scan(t, fdml.compose(base, MOUNT))
            if nan_every:
                s.ranges = [math.nan if k % nan_every == 0 else r for k, r in enumerate(s.ranges)]
            bag.write("/scan", s, t)


def localize(args):
    r = subprocess.run([CLI, "localize", "--map", "lab_lidar", "--resolution", "128", "--json"] + args,
                       capture_output=True, text=True, timeout=300)
    return r


def holds(estimates, base):
    for e in estimates:
        b = e["box"]
        if b[0] <= base[0] <= b[1] and b[2] <= base[1] <= b[3]:
            for k in (-1, 0, 1):
                if b[4] <= base[2] + 2 * math.pi * k <= b[5]:
                    return True
    return False


TRUTHS = [(0.8825, 0.3716, -1.5744), (1.5, 0.5, 0.4), (0.5, 1.0, 2.9)]


@pytest.mark.parametrize("truth", TRUTHS)
def test_beams_of_one_scan_with_odometry_in_tf(tmp_path, truth):
    path = str(tmp_path / "scan.bag")
    write_bag(path, (3.0, -2.0, 1.0), [truth] * 3, nan_every=7)
    r = localize(["--bag", path, "--beams", "8", "--tolerance", "0.01"])
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["bag"]["readings"] == 8 and j["bag"]["scans"] == 3 and j["bag"]["sensor_frame"] == "laser"
    assert j["bag"]["mounting"] == pytest.approx(list(MOUNT))
    assert holds(j["base_estimates"], truth), r.stdout


@pytest.mark.parametrize("odom_topic", [None, "/odom"])
def test_turning_in_place_one_beam_per_turn(tmp_path, odom_topic):
    truth0 = (0.5, 1.0, 0.4)
    turning = [fdml.compose(truth0, (0, 0, 0.05 * i)) for i in range(130)]  # 0.5 rad/s for 13 s
    path = str(tmp_path / "turn.bag")
    write_bag(path, (-7.0, 4.0, -2.0), turning, odom_topic=odom_topic)
    args = ["--bag", path, "--bag-mode", "turn", "--beams", "6", "--tolerance", "0.01"]
    if odom_topic:
        args += ["--odom-topic", odom_topic]
    r = localize(args)
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["bag"]["readings"] == 6
    # The base at the last reading: readings every pi/4 of turn, at 0.05 rad a scan.
    last = round(j["bag"]["last_stamp"] * 10) - 1000
    assert last == 80
    assert holds(j["base_estimates"], turning[last]), r.stdout
    assert not holds(j["base_estimates"], truth0), "the base turned 4 rad: its first pose is not where it is now"


def test_a_scan_swept_while_the_base_turns_takes_each_beams_own_odometry(tmp_path):
    # 360 beams over 0.1 s while the base turns at 3 rad/s: the last beam is 0.3 rad on from the first.
    truth0, rate, sweep, odom_frame = (0.8825, 0.3716, -1.5744), 3.0, 0.1, (1.0, 2.0, -0.5)
    t0 = rospy.Time(100)

    def base_at(t):
        return fdml.compose(truth0, (0, 0, rate * (t - t0.to_sec())))

    path = str(tmp_path / "swept.bag")
    with rosbag.Bag(path, "w") as bag:
        bag.write("/tf_static", TFMessage([transform(t0, "base_link", "laser", MOUNT)]), t0)
        for k in range(21):
            t = t0 + rospy.Duration(0.01 * k)
            bag.write("/tf", TFMessage([transform(t, "odom", "base_link", fdml.between(odom_frame, base_at(t.to_sec())))]), t)
        s = scan(t0 + rospy.Duration(0.05), (0, 0, 0))
        s.time_increment, s.scan_time = sweep / 360, sweep
        for i in range(360):
            sensor = fdml.compose(base_at(s.header.stamp.to_sec() + i * s.time_increment), MOUNT)
            s.ranges[i] = LAB.h(sensor[0], sensor[1], sensor[2] + s.angle_min + i * s.angle_increment)
        bag.write("/scan", s, s.header.stamp)
    r = localize(["--bag", path, "--beams", "8", "--tolerance", "0.01"])
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["bag"]["last_stamp"] > s.header.stamp.to_sec() + 0.08  # the stamp of the last beam taken
    assert holds(j["base_estimates"], base_at(j["bag"]["last_stamp"])), r.stdout


def test_chosen_beams_of_a_scan(tmp_path):
    truth = (1.5, 0.5, 0.4)
    path = str(tmp_path / "chosen.bag")
    write_bag(path, (0.0, 0.0, 0.0), [truth])
    r = localize(["--bag", path, "--beam-indices", "300,0,45,90,180,270", "--tolerance", "0.01"])
    assert r.returncode == 0, r.stderr
    j = json.loads(r.stdout)
    assert j["bag"]["beam_angles"] == pytest.approx([-math.pi + i * math.pi / 180 for i in (0, 45, 90, 180, 270, 300)])
    assert holds(j["base_estimates"], truth), r.stdout
    r = localize(["--bag", path, "--beam-indices", "0,360"])
    assert r.returncode != 0 and "beam index 360" in r.stderr


def test_bad_bags_name_the_file_and_the_reason(tmp_path):
    path = str(tmp_path / "empty.bag")
    write_bag(path, (0, 0, 0), [(0.8825, 0.3716, -1.5744)])
    r = localize(["--bag", path, "--scan-topic", "/nothing"])
    assert r.returncode != 0 and path in r.stderr and "/nothing" in r.stderr
    r = localize(["--bag", path, "--odom-frame", "world"])
    assert r.returncode != 0 and path in r.stderr and "transform" in r.stderr
    junk = tmp_path / "junk.bag"
    junk.write_text("not a bag")
    r = localize(["--bag", str(junk)])
    assert r.returncode != 0 and str(junk) in r.stderr
    r = localize(["--bag", path, "--measurements", path])
    assert r.returncode != 0
