"""
rosbag2 bags of the control loop <-> :class:`~piezo_force_control.evaluation.trace.Trace`.

ROS-free: ``rosbags`` reads and writes any rosbag2 storage (MCAP, sqlite3) with the ROS 2 Jazzy
typestore, so this works on a machine without ROS.

* :func:`read_trace`: a bag of the system's topics (``bag_recorder``, ``ros2 bag record``) as a
  Trace. The time base is the ``force`` header stamps; every per-step message carries the
  stamp of its step (``piezo_force_control.loop.protocol``), so each signal is matched to its
  sample by stamp, in lockstep and in real time alike. Position and velocity are the
  simulator's ground truth (``sim/joint_states``) where the bag has it, else what the
  stage measured (``joint_states``), as the offline runner's trace holds them. A bag noted
  ``ground_truth: measured`` (exact sensors: ``bag_recorder``'s ``truth_from_measured``)
  has the true contact force and state in ``force`` and ``joint_states``. A step the
  plant sent twice (same stamp) is kept once; a sample without a message of a topic gives
  NaN there. Times count from the run's first sample: a sim-time bag's stamps already do
  (sim time starts with the run), a wall-clock bag's (real time, a stage: stamps are system
  time) are taken relative to its first ``force`` stamp.
* :func:`write_trace`: a Trace as such a bag (tests, examples, replay with ``ros2 bag play``).
* :func:`salvage` (:mod:`.bag_files`, re-exported with the other storage helpers): the
  readable part of an MCAP bag whose recorder was killed (no summary, no metadata.yaml) as a
  proper bag.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
import json
import math
import os
from pathlib import Path
import re
from typing import Any

import numpy as np

from piezo_force_control.evaluation.bag_files import (bag_topics, BagError, custom_data,
                                                      is_closed_bag, salvage, typestore)
from piezo_force_control.evaluation.trace import Trace
from piezo_force_control.loop import profiles
from piezo_force_control.messages import cdr, topics

AXES = ('x', 'y', 'z')

SYSTEM_TIME_FROM = 1e6
"""
Without a ``clock`` note in the metadata (bags of other recorders), a first stamp at or
above this (s; 11.6 days) is taken for system time: no sim-time run starts that late."""


def _truth(quantity: str, like: topics.Topic) -> topics.Topic:
    """Return the optional ground-truth topic of ``quantity`` (``topics.GROUND_TRUTH_PREFIX``)."""
    return topics.Topic(topics.ground_truth_name(quantity), like.type, like.unit, '(simulator)',
                        (), f'Ground truth: {quantity}', stamped=True)


TRUE_CONTACT_FORCE = _truth('contact_force', topics.FORCE)
TRUE_DISTURBANCE = _truth('disturbance', topics.FORCE)
TRUE_JOINT_STATES = _truth('joint_states', topics.JOINT_STATES)
"""The ground truth a simulator may publish, by the naming convention (read where present)."""

_SIGNALS = (
    ('position', topics.JOINT_STATES, 0),
    ('velocity', topics.JOINT_STATES, 1),
    ('voltage', topics.COMMAND, 0),
    ('effort', topics.COMMAND, 1),
    ('disturbance_estimate', topics.COMMAND, 2),
    ('contact_force', TRUE_CONTACT_FORCE, 0),
    ('disturbance', TRUE_DISTURBANCE, 0),
)
"""Trace signal, the stamped topic and the index of its value (besides force, setpoint)."""


def _stamped_topics() -> dict[str, topics.Topic]:
    """Return every stamped topic a run's bag may hold, by name: the system's and the truth."""
    found = {t.name: t for t in (TRUE_CONTACT_FORCE, TRUE_DISTURBANCE, TRUE_JOINT_STATES)}
    found.update({t.name: t for t in topics.recorded() if t.stamped})
    return found


def _values(topic: topics.Topic, data: bytes, axis: int) -> tuple[float, ...]:
    """Return the values of one stamped message of a system topic (see ``_SIGNALS``)."""
    if topic.type == 'geometry_msgs/msg/WrenchStamped':
        return (cdr.wrench_force(data, axis),)
    if topic.type == 'sensor_msgs/msg/JointState':
        return cdr.joint_state_values(data)
    return cdr.vector3_values(data)


def topic_name(topic: topics.Topic, namespace: str = '') -> str:
    """Return the absolute name of a system topic in ``namespace`` (global ones unchanged)."""
    if topic.name.startswith('/'):
        return topic.name
    namespace = namespace.strip('/')
    return f'/{namespace}/{topic.name}' if namespace else f'/{topic.name}'


def _known_names() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Return (scenario names, controller names) that a bag's folder name may carry."""
    from piezo_force_control.laws.chain import MODES
    from piezo_force_control.resources import config_path
    folder = config_path('scenarios')
    scenarios = tuple(sorted((p.stem for p in folder.glob('*.yaml')), key=len, reverse=True)
                      if folder.is_dir() else ())
    return scenarios, tuple(MODES)


def names_from_path(path: str | os.PathLike) -> dict[str, str]:
    """
    Return ``scenario`` / ``controller`` named in a bag's path, e.g. ``nominal_pi/``.

    A name counts when it stands between separators (``_pi`` yes, ``piezo`` no); the bag's
    folder and its parent are searched, the folder first.
    """
    scenarios, controllers = _known_names()
    found: dict[str, str] = {}
    parts = Path(path).resolve().parts[-2:][::-1]
    for part in parts:
        for key, names in (('scenario', scenarios), ('controller', controllers)):
            if key in found:
                continue
            for name in names:
                if re.search(rf'(?<![A-Za-z0-9]){re.escape(name)}(?![A-Za-z0-9])', part):
                    found[key] = name
                    break
    return found


def _hold(times: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """Sample and hold ``values`` (logged at sorted ``times``) onto ``at``; NaN before."""
    out = np.full(at.shape, np.nan)
    if times.size == 0:
        return out
    index = np.searchsorted(times, at, side='right') - 1
    valid = index >= 0
    out[valid] = values[index[valid]]
    return out


def read_trace(bag_path: str | os.PathLike, setpoint: float | None = None,
               namespace: str = '', axis: str = 'z') -> Trace:
    """
    Read a bag of the system's topics as a :class:`Trace`.

    Parameters
    ----------
    bag_path : path-like
        The bag folder (any rosbag2 storage ``rosbags`` reads).
    setpoint : float, optional
        Desired force F_d (N) before the first ``force_setpoint`` message (the controller's
        parameter ``force_setpoint``). Default: the value ``bag_recorder`` noted in the
        bag's custom metadata; without either, samples before the first message are an
        error. A setpoint profile noted there (``profile``) gives those samples the
        profile's value at their stamp, t = 0 at the first recorded step (the controller's
        first in lockstep), as the controller's loop computed it.
    namespace : str
        Namespace the system ran in (its relative topic names are resolved in it).
    axis : str
        Axis of the ``force`` wrench that carries the contact force: x, y or z.

    Returns
    -------
    Trace
        Sampled at the ``force`` header stamps, in s from the run's first sample (module
        docstring). A missing ground-truth topic (``sim/disturbance``,
        ``sim/contact_force``; but in a bag noted ``ground_truth: measured`` the true contact
        force and state are ``force`` and ``joint_states``) or any other missing topic gives
        NaN. ``meta``: ``source``
        (the path); ``clock`` (``sim`` or ``system``: the bag's ``clock`` note, else
        :data:`SYSTEM_TIME_FROM` decides) and ``time_origin_s`` (the first sample's stamp,
        s, subtracted from a system-clock bag's times, 0 for sim time); ``scenario``;
        ``controller``, the law that ran, and ``controller_source``, where that name comes
        from: ``force_controller`` (its ``mode`` as the node reported it to
        ``bag_recorder``), ``metadata`` (the recorder's ``controller`` parameter) or
        ``path`` (the bag's folder name); ``samples_dropped`` when the plant re-sent steps.

    Raises
    ------
    BagError
        No ``force`` messages, or no setpoint for the first samples.

    """
    from rosbags.highlevel import AnyReader

    if axis not in AXES:
        raise ValueError(f'axis = {axis!r} must be one of {", ".join(AXES)}')
    index = AXES.index(axis)
    path = Path(bag_path)
    stamped = {topic_name(t, namespace): t for t in _stamped_topics().values()}
    by_stamp: dict[str, dict[int, tuple[float, ...]]] = {name: {} for name in stamped}
    force_name = topic_name(topics.FORCE, namespace)
    setpoint_name = topic_name(topics.FORCE_SETPOINT, namespace)
    log: list[int] = []
    values: list[float] = []
    sent = 0
    custom = custom_data(path)
    with AnyReader([path], default_typestore=typestore()) as reader:
        wanted = set(stamped) | {setpoint_name}
        connections = [c for c in reader.connections if c.topic in wanted]
        found = sorted({c.topic for c in reader.connections})
        # An empty list would mean "no filter" to rosbags: read nothing then.
        messages = reader.messages(connections=connections) if connections else ()
        for connection, timestamp, raw in messages:
            if connection.topic == setpoint_name:
                log.append(timestamp)
                values.append(cdr.float64_value(raw))
                continue
            sent += connection.topic == force_name
            # A step sent twice (the plant's re-send) is kept once: stamps name the step.
            by_stamp[connection.topic].setdefault(
                cdr.stamp(raw), _values(stamped[connection.topic], raw, index))
    forces = by_stamp[force_name]
    if not forces:
        raise BagError(f'{path}: no {force_name} messages (namespace {namespace!r}?); topics: '
                       + ', '.join(found))

    stamps = np.asarray(sorted(forces), dtype=np.int64)
    force = np.asarray([forces[stamp][0] for stamp in stamps.tolist()])
    aligned: dict[str, np.ndarray] = {}
    if custom.get('ground_truth') == 'measured':  # exact sensors: the bag left the repeats out
        known = _stamped_topics()
        for name, measured in topics.repeated_truth().items():
            true_name = topic_name(known[name], namespace)
            if not by_stamp[true_name]:
                by_stamp[true_name] = by_stamp[topic_name(measured, namespace)]
    truth = by_stamp[topic_name(TRUE_JOINT_STATES, namespace)]
    for signal, topic, position in _SIGNALS:
        if topic is topics.JOINT_STATES and truth:
            topic = TRUE_JOINT_STATES  # the true state where the simulator gives it
        rows = by_stamp[topic_name(topic, namespace)]
        aligned[signal] = np.asarray([rows[stamp][position] if stamp in rows else math.nan
                                      for stamp in stamps.tolist()])
    clock = custom.get('clock') or ('system' if stamps[0] >= SYSTEM_TIME_FROM * 1e9 else 'sim')
    origin = int(stamps[0]) if clock == 'system' else 0
    time = (stamps - origin) / 1e9
    desired = _hold(np.asarray(log, dtype=np.int64), np.asarray(values, dtype=float), stamps)
    before = np.isnan(desired)
    if setpoint is None and custom.get('force_setpoint'):
        setpoint = float(custom['force_setpoint'])  # the controller's, noted by bag_recorder
    if before.any():
        if setpoint is None:
            first = f'at t = {log[0] / 1e9:g} s' if log else 'none in the bag'
            raise BagError(f'{path}: {int(before.sum())} samples precede the first '
                           f'{setpoint_name} message ({first}): pass the setpoint (N) the '
                           'controller started with (evaluate --setpoint, read_trace(setpoint=))')
        desired[before] = setpoint
        if custom.get('profile'):
            shape = profiles.from_params(dict(json.loads(custom['profile']),
                                              force_setpoint=setpoint))
            if shape is not None:
                start = int(stamps[0])
                desired[before] = [shape((int(stamp) - start) * 1e-9)
                                   for stamp in stamps[before].tolist()]

    meta: dict[str, Any] = {'source': str(path), 'clock': clock,
                            'time_origin_s': origin / 1e9}
    meta.update(names_from_path(path))
    if meta.get('controller'):
        meta['controller_source'] = 'path'
    if custom.get('scenario'):
        meta['scenario'] = custom['scenario']
    for key, where in (('controller', 'metadata'), ('controller.mode', 'force_controller')):
        if custom.get(key):  # the controller's own report last: it is what ran
            meta['controller'], meta['controller_source'] = custom[key], where
    if sent > stamps.size:
        meta['samples_dropped'] = sent - int(stamps.size)
    return Trace(time=time, setpoint=desired, force=force, **aligned, meta=meta)


def write_trace(trace: Trace, path: str | os.PathLike, storage: str = 'mcap',
                namespace: str = '', axis: str = 'z', frame_id: str = 'piezo_tip',
                topics_to_write: Iterable[topics.Topic] | None = None) -> Path:
    """
    Write a :class:`Trace` as a bag of the system's topics, one message per sample and topic.

    Every message is logged at its sample time (plus ``meta['time_origin_s']``, s, if
    given: the system time of a wall-clock run's first sample); ``force`` carries the
    measured force on ``axis`` with header stamp = sample time, ``/clock`` the sample time,
    ``force_setpoint`` a message at the first sample and at every change. Ground-truth
    topics whose signal is all NaN are left out, as on a real stage. ``meta['scenario']`` /
    ``['controller']`` / ``['clock']`` go into the bag's custom metadata.

    Parameters
    ----------
    trace : Trace
        The run.
    path : path-like
        New bag folder (must not exist).
    storage : str
        ``mcap`` or ``sqlite3``.
    namespace, axis, frame_id : str
        As the system would publish them.
    topics_to_write : iterable of Topic, optional
        Only these topics (default: every one of ``topics.recorded()``).

    Returns
    -------
    Path
        The bag folder.

    """
    from piezo_force_control.recording.qos import for_topic
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
    if storage not in plugins:
        raise ValueError(f'storage = {storage!r} must be one of {", ".join(plugins)}')
    if axis not in AXES:
        raise ValueError(f'axis = {axis!r} must be one of {", ".join(AXES)}')
    store = typestore()
    chosen = list(topics.recorded() if topics_to_write is None else topics_to_write)
    origin = float(trace.meta.get('time_origin_s') or 0.0)  # a system-clock run's first stamp
    stamps = np.rint((np.asarray(trace.time) + origin) * 1e9).astype(np.int64)
    signals = {topic: [name for name, t, _ in _SIGNALS if t.name == topic.name]
               for topic in chosen}
    frame = frame_id.encode()
    index = AXES.index(axis)
    out = Path(path)
    writer = Writer(out, version=9, storage_plugin=plugins[storage])
    for key in ('scenario', 'controller', 'clock'):
        if trace.meta.get(key):
            writer.set_custom_data(key, str(trace.meta[key]))
    writer.open()
    try:
        connections = {}
        for topic in chosen:
            names = signals[topic]
            if topic.name == TRUE_JOINT_STATES.name:
                continue  # the true state is no signal of a Trace
            if names and not any(np.isfinite(getattr(trace, name)).any() for name in names):
                continue
            connections[topic] = writer.add_connection(
                topic_name(topic, namespace), topic.type, typestore=store,
                offered_qos_profiles=[for_topic(topic)])
        last_setpoint = math.nan
        columns = {name: np.asarray(getattr(trace, name), dtype=float).tolist()
                   for name in ('force', 'setpoint', *(row[0] for row in _SIGNALS))}
        for i, stamp in enumerate(stamps.tolist()):
            for topic, connection in connections.items():
                if topic is topics.CLOCK:
                    data = cdr.HEADER + cdr.stamp_bytes(stamp)
                elif topic is topics.FORCE:
                    data = cdr.wrench(stamp, frame, index, columns['force'][i])
                elif topic is topics.FORCE_SETPOINT:
                    value = columns['setpoint'][i]
                    if value == last_setpoint:
                        continue
                    last_setpoint = value
                    data = cdr.float64(value)
                elif topic is topics.JOINT_STATES:
                    data = cdr.joint_state(stamp, frame, b'piezo_' + axis.encode(),
                                           columns['position'][i], columns['velocity'][i])
                elif topic is topics.COMMAND:
                    data = cdr.vector3(stamp, frame, columns['voltage'][i], columns['effort'][i],
                                       columns['disturbance_estimate'][i])
                elif topic.name in (TRUE_CONTACT_FORCE.name, TRUE_DISTURBANCE.name):
                    data = cdr.wrench(stamp, frame, index, columns[signals[topic][0]][i])
                else:
                    continue  # no signal of the trace for it (sim/joint_states)
                writer.write(connection, stamp, data)
    except BaseException:
        writer.close()
        raise
    writer.close()
    return out


__all__: Sequence[str] = ('AXES', 'BagError', 'bag_topics', 'custom_data', 'is_closed_bag',
                          'names_from_path',
                          'read_trace', 'salvage', 'topic_name', 'typestore', 'write_trace')
