"""Test bags in the formats real ``ros2 bag record`` leaves behind, Humble to Jazzy.

rosbags writes metadata versions 8 and 9 only; older versions are produced the way rosbag2
itself differed (rosbags ``DirectoryReader`` docstring and metadata.py):
v4 QoS as a YAML string, no ``files``; v5 adds ``files``; v6 ``custom_data``; v7
``type_description_hash``; v8 ``ros_distro``; v9 QoS as a list with named enums.
A Humble sqlite3 store has schema 3: no ``message_definitions`` table and no hash column.
"""

from __future__ import annotations

import hashlib
import shutil
import sqlite3
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
import yaml

from hybrid_nav_ros.bags.qos import RELIABLE, SENSOR_DATA

TS = get_typestore(Stores.ROS2_JAZZY)
T = TS.types
WALL_T0 = 1_760_000_000_000_000_000        # a 2025 wall-clock epoch in ns


@dataclass(frozen=True)
class Recorded:
    """One message to write: topic, type, log time, raw CDR bytes."""

    topic: str
    msgtype: str
    t_ns: int
    data: bytes


def _time(ns: int):
    return T['builtin_interfaces/msg/Time'](sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def odom_bytes(x: float, y: float, stamp_ns: int) -> bytes:
    """A serialized Odometry at (x, y) stamped ``stamp_ns``."""
    hdr = T['std_msgs/msg/Header'](stamp=_time(stamp_ns), frame_id='odom')
    msg = T['nav_msgs/msg/Odometry'](
        header=hdr, child_frame_id='base_link',
        pose=T['geometry_msgs/msg/PoseWithCovariance'](
            pose=T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)),
            covariance=np.zeros(36)),
        twist=T['geometry_msgs/msg/TwistWithCovariance'](
            twist=twist(0.0, 0.0), covariance=np.zeros(36)))
    return bytes(TS.serialize_cdr(msg, 'nav_msgs/msg/Odometry'))


def twist(vx: float, vy: float):
    """A rosbags Twist (vx, vy)."""
    v3 = T['geometry_msgs/msg/Vector3']
    return T['geometry_msgs/msg/Twist'](linear=v3(x=vx, y=vy, z=0.0), angular=v3(x=0.0, y=0.0,
                                                                                 z=0.0))


def twist_bytes(vx: float, vy: float = 0.0) -> bytes:
    """A serialized Twist."""
    return bytes(TS.serialize_cdr(twist(vx, vy), 'geometry_msgs/msg/Twist'))


def synthetic_run(n: int = 20, period_ns: int = 50_000_000, t0_ns: int = WALL_T0,
                  stamp0_ns: int | None = None) -> list[Recorded]:
    """odom + cmd_vel at ``period_ns``; stamps from ``stamp0_ns`` (sim time) or = log time."""
    stamp0 = t0_ns if stamp0_ns is None else stamp0_ns
    out = []
    for i in range(n):
        t = t0_ns + i * period_ns
        out.append(Recorded('/odom', 'nav_msgs/msg/Odometry', t,
                            odom_bytes(0.01 * i, 0.0, stamp0 + i * period_ns)))
        out.append(Recorded('/cmd_vel', 'geometry_msgs/msg/Twist', t + 1_000_000,
                            twist_bytes(0.2 + 0.001 * i)))
    return out


def write_bag(path: Path, messages: Iterable[Recorded], storage: str = 'sqlite3',
              version: int = 9) -> Path:
    """A bag written with rosbags (v8 or v9), with definitions and QoS for each topic."""
    messages = list(messages)
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    with Writer(path, version=version, storage_plugin=plugin) as writer:
        conns = {}
        for m in messages:
            if m.topic not in conns:
                qos = SENSOR_DATA if 'scan' in m.topic else RELIABLE
                conns[m.topic] = writer.add_connection(m.topic, m.msgtype, typestore=TS,
                                                       offered_qos_profiles=[qos])
        for m in messages:
            writer.write(conns[m.topic], m.t_ns, m.data)
    return path


def downgrade_metadata(bag: Path, version: int) -> None:
    """Rewrite a v8 bag's metadata.yaml as version 4-7 wrote it (later fields dropped).

    The QoS string stays as v8 wrote it (a YAML string with integer enums, as v4-v8 do): it
    must equal the one in the storage file, or rosbags matches no connection.
    """
    meta_path = bag / 'metadata.yaml'
    doc = yaml.safe_load(meta_path.read_text())
    info = doc['rosbag2_bagfile_information']
    info['version'] = version
    info.pop('ros_distro', None)
    for topic in info['topics_with_message_count']:
        md = topic['topic_metadata']
        if version < 7:
            md.pop('type_description_hash', None)
    if version < 6:
        info.pop('custom_data', None)
    if version < 5:
        info.pop('files', None)
    meta_path.write_text(_yaml_text(doc))


def humble_sqlite(bag: Path) -> None:
    """Turn a rosbags sqlite3 store into Humble's schema 3 (no definitions, no hash)."""
    db = next(bag.glob('*.db3'))
    con = sqlite3.connect(db)
    con.executescript("""
        DROP TABLE message_definitions;
        CREATE TABLE topics_old(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
            serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
        INSERT INTO topics_old SELECT id, name, type, serialization_format, offered_qos_profiles
            FROM topics;
        DROP TABLE topics;
        ALTER TABLE topics_old RENAME TO topics;
        UPDATE schema SET schema_version = 3, ros_distro = 'humble';
    """)
    con.commit()
    con.close()


def bare_mcap(bag: Path, dest: Path) -> Path:
    """Move a bag's .mcap to ``dest`` and drop the rest (metadata.yaml)."""
    src = next(bag.glob('*.mcap'))
    shutil.move(src, dest)
    shutil.rmtree(bag)
    return dest


def tree_digest(path: Path) -> str:
    """SHA-256 over every file name and content under ``path`` (or of the file itself)."""
    h = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob('*') if p.is_file())
    for f in files:
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _yaml_text(obj: object) -> str:
    return yaml.safe_dump(obj, default_flow_style=False, sort_keys=False)
