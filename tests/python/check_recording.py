"""Reads a dumpsim recording with independent readers and prints what they found as JSON.

* `mcap` + `mcap-ros2-support`: decodes every message from the schema text stored in the file
  (the .msg definitions), so a wrong schema, CDR layout or encoding fails here.
* `rosbags`: opens the .mcap the way its rosbag2 reader does (profile `ros2`, the `rosbag2`
  metadata record, QoS metadata) and deserializes with types registered from the file's own
  message definitions.
"""

import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def with_mcap(path):
    out = {"profile": None, "topics": {}, "grain_steps": [], "grain_lengths_ok": True,
           "statics_once_ok": True, "field_shapes_ok": True, "schemas": {}, "metadata": {}, "attachments": []}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        out["profile"] = reader.get_header().profile
        summary = reader.get_summary()
        for s in summary.schemas.values():
            out["schemas"][s.name] = s.encoding
        for m in reader.iter_metadata():
            out["metadata"][m.name] = sorted(m.metadata.keys())
        for a in reader.iter_attachments():
            out["attachments"].append(a.name)
        for schema, channel, message, ros in reader.iter_decoded_messages():
            t = out["topics"].setdefault(channel.topic, {"count": 0, "type": schema.name})
            t["count"] += 1
            if schema.name == "dumpsim_msgs/msg/GrainStates":
                # Contract version 2: ids, diameters and densities in the first grain states
                # recorded, empty in the others.
                first = not out["grain_steps"]
                out["grain_steps"].append(ros.step)
                n = len(ros.x)
                for name in ("z", "vx", "vz", "omega", "fluid_fx", "fluid_fz", "contact_fz"):
                    if len(getattr(ros, name)) != n:
                        out["grain_lengths_ok"] = False
                for name in ("ids", "diameter", "density"):
                    if len(getattr(ros, name)) != (n if first else 0):
                        out["statics_once_ok"] = False
                out["last_grain_x_sum"] = float(sum(ros.x))
            if schema.name == "dumpsim_msgs/msg/FluidField":
                nx, nz = ros.nx, ros.nz
                if (len(ros.u) != (nx + 1) * nz or len(ros.w) != nx * (nz + 1)
                        or len(ros.density) != nx * nz or len(ros.pressure) != nx * nz):
                    out["field_shapes_ok"] = False
            if schema.name == "rosgraph_msgs/msg/Clock":
                out["last_clock"] = [ros.clock.sec, ros.clock.nanosec]
    return out


def with_rosbags(path):
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    out = {"topics": {}, "qos_ok": True}
    store = get_typestore(Stores.EMPTY)
    with AnyReader([Path(path)], default_typestore=store) as reader:
        for c in reader.connections:
            qos = getattr(c.ext, "offered_qos_profiles", None)
            if not qos:
                out["qos_ok"] = False
        for conn, _ts, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            t = out["topics"].setdefault(conn.topic, {"count": 0, "type": conn.msgtype})
            t["count"] += 1
            if conn.msgtype == "dumpsim_msgs/msg/GrainStates":
                out["last_grain_step"] = int(msg.step)
    return out


if __name__ == "__main__":
    p = sys.argv[1]
    print(json.dumps({"mcap": with_mcap(p), "rosbags": with_rosbags(p)}))
