"""Decodes a spindle cycle/scene MCAP as Foxglove would and checks it.

usage: scene_check.py FILE.mcap [--part PART.toml] [--urdf ROBOT.urdf]

Every channel must carry its schema; ROS 2 messages are decoded with
mcap-ros2-support, foxglove.SceneUpdate messages as JSON (and validated
against the embedded JSON Schema when the jsonschema package is present).
Checks: the /tf tree composed from `world` to `tool` equals /tool_pose at
every stamp (FK through the link frames); every /tf message lists the same
links; the tool path is the /tool_pose positions in time order. A
movement_costs scene (a /scene/reach topic, no tool path) has one marker per
pose naming the task visited, each task at most once; with --part the tool
is on each visited task (position and spindle axis) and exactly the visited
tasks carry reach metadata. With
--part: every box is a cube of the part file's centre and size, every mesh a
triangle list with the STL file's triangles (numpy-stl), every task an arrow
along its spindle axis ending at its position. With --urdf: the URDF text is
on /robot_description and every link frame is a link of the URDF.
"""
import argparse
import json
import math
import sys
import tomllib
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

TOL = 1e-9
# FK of an IK solution against the task pose it solves.
IK_TOL = 1e-7


def fail(msg):
    print(f"scene_check: {msg}", file=sys.stderr)
    sys.exit(1)


def qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def qrot(q, v):
    x, y, z, _ = qmul(qmul(q, (v[0], v[1], v[2], 0.0)), (-q[0], -q[1], -q[2], q[3]))
    return (x, y, z)


def compose(a, b):
    """(t, q) of a * b."""
    ta, qa = a
    tb, qb = b
    r = qrot(qa, tb)
    return ((ta[0] + r[0], ta[1] + r[1], ta[2] + r[2]), qmul(qa, qb))


def rpy_matrix(rpy_deg):
    x, y, z = (math.radians(v) for v in rpy_deg)
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    # R = Rz Ry Rx
    return [[cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx],
            [sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx],
            [-sy, cy * sx, cy * cx]]


def close(a, b, tol=TOL):
    return all(abs(x - y) <= tol for x, y in zip(a, b))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mcap")
    ap.add_argument("--part")
    ap.add_argument("--urdf")
    args = ap.parse_args()

    ros2 = DecoderFactory()
    decoders = {}
    by_topic = {}
    schemas = {}
    with open(args.mcap, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema is None or not schema.data:
                fail(f"{channel.topic}: no schema in the file")
            schemas[channel.topic] = (schema.name, schema.encoding, schema.data)
            if channel.message_encoding == "cdr":
                if schema.id not in decoders:
                    decoders[schema.id] = ros2.decoder_for("cdr", schema)
                value = decoders[schema.id](message.data)
            elif channel.message_encoding == "json":
                value = json.loads(message.data)
            else:
                fail(f"{channel.topic}: unexpected message encoding {channel.message_encoding}")
            by_topic.setdefault(channel.topic, []).append((message.log_time, value))

    # A movement_costs scene visits the tasks' reach configurations instead of playing a tour.
    reach = "/scene/reach" in by_topic
    for topic in ["/joint_states", "/tool_pose", "/tf", "/scene/reach" if reach else "/scene/tool_path"]:
        if topic not in by_topic:
            fail(f"topic {topic} missing; have {sorted(by_topic)}")
    if schemas["/tf"][0] != "tf2_msgs/msg/TFMessage":
        fail(f"/tf has schema {schemas['/tf'][0]}")

    validate = None
    try:
        import jsonschema  # optional: structural checks below run either way
        validate = jsonschema.validate
    except ImportError:
        pass
    for topic, (name, encoding, data) in schemas.items():
        if name == "foxglove.SceneUpdate":
            if encoding != "jsonschema":
                fail(f"{topic}: schema encoding {encoding}")
            schema = json.loads(data)
            for _, msg in by_topic[topic]:
                if validate:
                    validate(msg, schema)
                for e in msg["entities"]:
                    for key in ["frame_id", "id", "arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"]:
                        if key not in e:
                            fail(f"{topic}: entity {e.get('id')} lacks {key}")

    # FK through /tf equals /tool_pose at every stamp (paired in order: a
    # leg's first sample may share the stamp of the hold before it).
    if len(by_topic["/tf"]) != len(by_topic["/tool_pose"]):
        fail("/tf and /tool_pose differ in message count")
    frames = None
    for (t, msg), (t_pose, pose) in zip(by_topic["/tf"], by_topic["/tool_pose"]):
        if t != t_pose:
            fail(f"/tf at {t} has no /tool_pose at the same stamp (next pose at {t_pose})")
        tree = {}
        for tr in msg.transforms:
            tt, rr = tr.transform.translation, tr.transform.rotation
            tree[tr.child_frame_id] = (tr.header.frame_id, ((tt.x, tt.y, tt.z), (rr.x, rr.y, rr.z, rr.w)))
        names = sorted(tree)
        if frames is None:
            frames = names
        elif names != frames:
            fail(f"/tf at {t}: frames {names} differ from {frames}")
        chain, frame = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)), "tool"
        seen = 0
        while frame != "world":
            if frame not in tree or seen > len(tree):
                fail(f"/tf at {t}: no path from tool to world (stuck at {frame})")
            parent, local = tree[frame]
            chain = compose(local, chain)
            frame, seen = parent, seen + 1
        p, q = pose.pose.position, pose.pose.orientation
        q_ref = (q.x, q.y, q.z, q.w)
        if not close(chain[0], (p.x, p.y, p.z)):
            fail(f"at {t}: tool position by /tf {chain[0]} != /tool_pose {(p.x, p.y, p.z)}")
        sign = 1.0 if sum(a * b for a, b in zip(chain[1], q_ref)) >= 0 else -1.0
        if not close([sign * v for v in chain[1]], q_ref):
            fail(f"at {t}: tool orientation by /tf {chain[1]} != /tool_pose {q_ref}")
    path = []
    visits = {}
    if reach:
        # One marker per visit, at the stamp of its pose, naming the task the robot stands at.
        stamps = [t for t, _ in by_topic["/tool_pose"]]
        marks = [(t, msg["entities"][0]) for t, msg in by_topic["/scene/reach"]]
        if [t for t, _ in marks] != stamps:
            fail("/scene/reach markers and /tool_pose stamps differ")
        for (t, e), (_, pose) in zip(marks, by_topic["/tool_pose"]):
            task = {kv["key"]: kv["value"] for kv in e["metadata"]}["task"]
            if task in visits:
                fail(f"task {task} visited twice")
            visits[task] = pose.pose
    else:
        path = by_topic["/scene/tool_path"][0][1]["entities"][0]["lines"][0]["points"]
        expected = [m.pose.position for _, m in by_topic["/tool_pose"]]
        if len(path) != len(expected) or any(not close((a["x"], a["y"], a["z"]), (b.x, b.y, b.z)) for a, b in zip(path, expected)):
            fail("tool path differs from the /tool_pose positions")

    checked = []
    if args.part:
        part_file = Path(args.part)
        part = tomllib.loads(part_file.read_text())
        entities = {}
        for topic in ["/scene/part", "/scene/tasks"]:
            for _, msg in by_topic.get(topic, []):
                for e in msg["entities"]:
                    entities[e["id"]] = e
        for o in part.get("obstacles", []):
            shape = o["shape"]
            eid = f"{o.get('role', 'workpiece')}/{o['id']}"
            if shape["kind"] == "box":
                if eid not in entities:
                    fail(f"box {eid} not in the scene")
                cube = entities[eid]["cubes"][0]
                c, s = cube["pose"]["position"], cube["size"]
                if not close((c["x"], c["y"], c["z"]), [v / 1000 for v in shape["center_mm"]]):
                    fail(f"{eid}: centre {c} != {shape['center_mm']} mm")
                if not close((s["x"], s["y"], s["z"]), [v / 500 for v in shape["half_extents_mm"]]):
                    fail(f"{eid}: size {s} != 2 x {shape['half_extents_mm']} mm")
                checked.append(eid)
            elif shape["kind"] == "mesh":
                from stl import mesh as stl_mesh
                if eid not in entities:
                    fail(f"mesh {eid} not in the scene")
                tri = entities[eid]["triangles"][0]
                pts, idx = tri["points"], tri["indices"]
                scale = shape.get("scale_to_m", 1e-3)
                got = sorted(tuple(sorted(tuple(round(pts[i][k], 9) for k in "xyz") for i in idx[j:j + 3]))
                             for j in range(0, len(idx), 3))
                ref = stl_mesh.Mesh.from_file(str(part_file.parent / shape["path"]))
                want = sorted(tuple(sorted(tuple(round(float(v) * scale, 9) for v in vertex) for vertex in t))
                              for t in ref.vectors)
                if got != want:
                    fail(f"{eid}: {len(got)} triangles differ from the {len(want)} of {shape['path']}")
                checked.append(eid)
        for task in part["tasks"]:
            e = entities.get(f"task/{task['id']}")
            if e is None:
                fail(f"task {task['id']} not in the scene")
            a = e["arrows"][0]
            pos, q = a["pose"]["position"], a["pose"]["orientation"]
            direction = qrot((q["x"], q["y"], q["z"], q["w"]), (1.0, 0.0, 0.0))
            length = a["shaft_length"] + a["head_length"]
            tip = [pos[k] + length * d for k, d in zip("xyz", direction)]
            if not close(tip, [v / 1000 for v in task["position_mm"]]):
                fail(f"task {task['id']}: arrow tip {tip} != {task['position_mm']} mm")
            if "rpy_deg" in task:
                r = rpy_matrix(task["rpy_deg"])
                if not close(direction, [r[0][2], r[1][2], r[2][2]]):
                    fail(f"task {task['id']}: arrow {direction} not along the tool z axis")
            if reach:
                facts = {kv["key"]: kv["value"] for kv in e["metadata"]}
                visited = visits.get(task["id"])
                if (visited is not None) != ("theta_deg" in facts):
                    fail(f"task {task['id']}: visited {visited is not None}, metadata {facts}")
                if visited is not None:
                    # The reach configuration puts the tool on the task: FK(IK) at the contact point, spindle axis along the task's.
                    p, q = visited.position, visited.orientation
                    if not close((p.x, p.y, p.z), [v / 1000 for v in task["position_mm"]], IK_TOL):
                        fail(f"task {task['id']}: tool at {(p.x, p.y, p.z)} in its reach configuration, task at {task['position_mm']} mm")
                    z = qrot((q.x, q.y, q.z, q.w), (0.0, 0.0, 1.0))
                    if not close(z, direction, IK_TOL):
                        fail(f"task {task['id']}: tool axis {z} in its reach configuration, task axis {direction}")
            checked.append(f"task/{task['id']}")

    if args.urdf:
        text = Path(args.urdf).read_text()
        if "/robot_description" not in by_topic:
            fail("no /robot_description for a URDF robot")
        if by_topic["/robot_description"][0][1].data != text:
            fail("/robot_description differs from the URDF file")
        import xml.etree.ElementTree as ET
        links = {link.get("name") for link in ET.fromstring(text).iter("link")}
        unknown = [f for f in frames if f not in links and f != "tool"]
        if unknown:
            fail(f"frames {unknown} are not URDF links")
        checked.append("robot_description")

    walk = f"{len(visits)} task visits" if reach else f"{len(path)} path points"
    print(f"ok: {args.mcap}: {len(by_topic['/tf'])} transforms of {len(frames)} frames match /tool_pose; "
          f"{walk}; checked {len(checked)} scene entities")


if __name__ == "__main__":
    main()
