#!/usr/bin/env python3
"""Writes the binary seeds of the fuzz corpora (tests/fuzz/corpus/<target>/seed_*): the request
protos, encoded by protoc from the text below, and the frame and number inputs. The text inputs
(URDF, YAML, candump, JSON) are files of the corpus themselves. Run from anywhere after changing
a seed: python3 tests/fuzz/make_seeds.py (needs protoc). Regression inputs of crashes are kept as
libFuzzer wrote them (crash-*), not generated here."""
import os
import struct
import subprocess

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CORPUS = os.path.join(ROOT, "tests", "fuzz", "corpus")
PROTO = os.path.join(ROOT, "proto")

A = [1.5707963267948966, 0.5226, 1.2266, 0, 1.3923926535897935, 0]  # the scenario's A
B = [-1.5707963267948966, 0.2283, 1.4949, 0, 1.4183926535897933, 0]  # and B


def encode(message, text, proto_file):
    return subprocess.run(
        ["protoc", "-I", PROTO, "--encode=vrc.v1." + message, "vrc/v1/" + proto_file],
        input=text.encode(), capture_output=True, check=True).stdout


def write(target, name, data):
    os.makedirs(os.path.join(CORPUS, target), exist_ok=True)
    with open(os.path.join(CORPUS, target, "seed_" + name), "wb") as f:
        f.write(data)


def values(q):
    return " ".join("values: %r" % v for v in q)


def doubles(field, q):
    return " ".join("%s: %r" % (field, v) for v in q)


# --- collision_request: byte 0 = method | 0x08 (fill model hash) | 0x10 (fill scene hash).
COL = "collision.proto"
FILL = 0x08 | 0x10
SCENE = """scene {
  objects { name: "wall" shape { box { size_m { x: 0.06 y: 0.6 z: 0.48 } } }
            pose { position_m { x: 0.47 z: 0.22 } rpy_rad { yaw: 0.1 } } }
  objects { name: "ball" shape { sphere { radius_m: 0.1 } } pose { position_m { x: 0.3 y: 0.3 z: 0.5 }
            quaternion { w: 1 } } }
  objects { name: "tri" shape { mesh { vertices_m: [0, 0, 0, 1, 0, 0, 0, 1, 0] triangles: [0, 1, 2] } } }
  attached { name: "box" link: "tool" shape { cylinder { radius_m: 0.04 length_m: 0.08 } }
             touch_links: "tool" touch_links: "link_6" }
}"""
collision = [
    ("model_info", 0, "GetModelInfoRequest", ""),
    ("register_scene", 1, "RegisterSceneRequest", SCENE),
    ("link_pose", 2 | FILL, "CheckLinkPoseRequest",
     "context {} link_index: 3 pose { position_m { x: 0.47 z: 0.22 } matrix { row_major: [1, 0, 0, 0, 1, 0, 0, 0, 1] } }"),
    ("link_poses_short", 3 | FILL, "CheckLinkPosesRequest",
     "context {} poses { position_m { z: 1 } } poses { quaternion { w: 0 } }"),
    ("angles_a", 4 | FILL, "CheckAnglesRequest", "context {} " + doubles("positions", A)),
    ("angles_inline_scene", 4 | FILL, "CheckAnglesRequest",
     "context { %s } %s" % (SCENE, doubles("positions", [0, 1.2, 1.0, 0, 0.5, 0]))),
    ("angles_no_hash", 4, "CheckAnglesRequest",
     "context { model_hash: \"x\" scene_hash: \"y\" } positions: 0"),
    ("batch_all", 5 | FILL, "CheckBatchRequest",
     "context {} mode: MODE_ALL num_joints: 6 %s" % doubles("positions", A + B + [0, 2.0, 0, 0, 0, 0])),
    ("batch_first_free_motion", 5 | FILL, "CheckBatchRequest",
     "context {} mode: MODE_FIRST_FREE num_joints: 6 %s %s motion_max_step: 0.2"
     % (doubles("positions", B + A), doubles("motion_from", A))),
    ("motion", 6 | FILL, "CheckMotionRequest",
     "context {} %s %s max_step: 0.1" % (doubles("from", A), doubles("to", B))),
    ("find_contact", 7 | FILL, "CheckAnglesRequest",
     "context {} " + doubles("positions", [0, 2.0, 0.5, 0, 0, 0])),
]
for name, flags, message, text in collision:
    write("collision_request", name, bytes([flags]) + encode(message, text, COL))

# --- plan_request: byte 0 even = PlanRequest, odd = PlanResponse.
PL = "planner.proto"
plan = [
    ("ptp", 0, "PlanRequest",
     "type: PLANNING_TYPE_PTP start { %s } goal_joints { %s } velocity_scaling: 0.5" % (values(A), values(B))),
    ("lin_pose", 0, "PlanRequest",
     "type: PLANNING_TYPE_LIN start { %s } goal_pose { position_m { x: 0.3 y: 0.2 z: 0.4 } rpy_rad { roll: 3.14 } } cycle_s: 0.01"
     % values(A)),
    ("circ", 0, "PlanRequest",
     "type: PLANNING_TYPE_CIRC start { %s } goal_pose { position_m { x: 0.3 y: -0.2 z: 0.4 } quaternion { x: 1 } } via_position_m { x: 0.4 z: 0.4 }"
     % values(A)),
    ("rrt_constraint_scene", 0, "PlanRequest",
     "type: PLANNING_TYPE_RRT start { %s } goal_joints { %s } constraint { tool_axis_e { z: 1 } tolerance_rad: 0.17 } seed: 4 %s "
     "rrt { step: 0.05 goal_distance_m: 0.05 max_iterations: 1000 expansion: EXPANSION_SET_SINGLE_JOINT shortcut_iterations: -1 }"
     % (values(A), values(B), SCENE)),
    ("connect_bad", 0, "PlanRequest",
     "type: PLANNING_TYPE_CONNECT start { values: 0 } goal_joints { %s } connect { max_iterations: 200000 range: -1 } velocity_scaling: 2"
     % values(B)),
    ("response", 1, "PlanResponse",
     "trajectory { joint_names: [\"a1\", \"a2\"] cycle_s: 0.025 points { time_from_start_s: 0 positions: [0, 0] velocities: [0, 0] } "
     "points { time_from_start_s: 0.025 positions: [0.01, 0] } } waypoints { values: [0, 0] } goal { values: [0.01, 0] } "
     "stats { planning_time_s: 0.1 iterations: 3 } model_hash: \"m\" seed: 1"),
]
for name, flag, message, text in plan:
    write("plan_request", name, bytes([flag]) + encode(message, text, PL))

# --- machinebox_request: byte 0 even = ExecuteTrajectoryRequest; odd = setpoint messages.
MB = "machinebox.proto"
NAMES = ["joint_%d" % i for i in range(1, 7)]


def accelerate(n, a, dt=0.025):
    """Joint 1 accelerates at a for n cycles then brakes at a for n cycles (the others rest)."""
    points = []
    for k in range(2 * n + 1):
        t = k * dt
        if k <= n:
            q, v, acc = 0.5 * a * t * t, a * t, a
        else:
            tb = t - n * dt
            q = 0.5 * a * (n * dt) ** 2 + a * n * dt * tb - 0.5 * a * tb * tb
            v, acc = a * n * dt - a * tb, -a
        points.append((t, [q, 0, 0, 0, 0, 0], [v, 0, 0, 0, 0, 0], [acc, 0, 0, 0, 0, 0]))
    return points


def trajectory(points, names=NAMES):
    text = " ".join('joint_names: "%s"' % n for n in names) + " cycle_s: 0.025 "
    for t, q, v, acc in points:
        text += "points { time_from_start_s: %r %s %s %s } " % (
            t, doubles("positions", q), doubles("velocities", v), doubles("accelerations", acc))
    return text


write("machinebox_request", "execute_ok",
      b"\x00" + encode("ExecuteTrajectoryRequest",
                       'client_id: "fuzz" trajectory { %s }' % trajectory(accelerate(5, 1.0)), MB))
write("machinebox_request", "execute_too_fast",
      b"\x00" + encode("ExecuteTrajectoryRequest",
                       'client_id: "fuzz" trajectory { %s }' % trajectory(accelerate(3, 40.0)), MB))
write("machinebox_request", "execute_far_start",
      b"\x00" + encode("ExecuteTrajectoryRequest",
                       'trajectory { %s points { time_from_start_s: 0 %s } }' % (
                           " ".join('joint_names: "%s"' % n for n in NAMES), doubles("positions", A)), MB))


def stream(setpoints):
    out = b"\x01"
    for seq, q, cycles in setpoints:
        m = encode("SetpointMessage", 'client_id: "fuzz" sequence: %d positions { %s }' % (seq, values(q)), MB)
        assert len(m) < 256
        out += bytes([len(m)]) + m + bytes([cycles])
    return out


ramp = [(k, [0.5 * 1.0 * (k * 0.025) ** 2, 0, 0, 0, 0, 0], 1) for k in range(8)]
write("machinebox_request", "stream_ramp", stream(ramp))
write("machinebox_request", "stream_gap_jump",
      stream([(0, [0] * 6, 1), (1, [0.0003, 0, 0, 0, 0, 0], 3), (9, [0.2, 0, 0, 0, 0, 0], 2),
              (9, [0.0, 0, 0, 0, 0, 0], 7)]))

# --- powercube: byte 0 even = host side, odd = module side; frames [id lo, id hi, dlc, data...]
# then (host) an action byte or (modules) a clock step byte, as FuzzedDataProvider takes them
# (integers from the END of the data, bytes from the front: see FuzzedDataProvider.h). Written
# as plain frames; the fuzzer finds the rest.
def frame(can_id, payload):
    return struct.pack("<H", can_id) + bytes([len(payload)]) + bytes(payload)


answers = b"".join(frame(0xA0 + m, [0x0A, p] + list(struct.pack("<f", v)))
                   for m in (1, 2, 3) for p, v in ((0x45, -2.0), (0x46, 2.0), (0x48, 1.5), (0x4A, 6.0)))
write("powercube", "host_discover_answers", b"\x00" + answers)
write("powercube", "host_state", b"\x00" + frame(0xA1, [0x0A, 0x3C] + list(struct.pack("<f", 0.1)))
      + frame(0xA1, [0x0A, 0x27, 0x02, 0, 0, 0]))
requests = (frame(0x100, [0x00]) + frame(0xE1, [0x0B, 0x06] + list(struct.pack("<fH", 0.1, 25)))
            + frame(0x100, [0x0F]) + frame(0xC2, [0x0A, 0x3C]) + frame(0x100, [0x07, 0x00])
            + frame(0xE3, [0x08, 0x39, 0, 0, 0, 0]) + frame(0xE1, [0x02]) + frame(0xE1, [0x01]))
write("powercube", "modules_requests", b"\x01" + requests)

# --- machine_config: the --modules text, a newline, then numbers for FuzzedDataProvider.
write("machine_config", "default_map", b"\n" + bytes(64))
write("machine_config", "signs_offsets", b"1:0:1,2:0.1:-1,3:0:1,4:-0.2:1,5:0:-1,6:0:1\n" + bytes(range(64)))
write("machine_config", "bad_map", b"1:0:1,1:x:2,40:0:1\n")
