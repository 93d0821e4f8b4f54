"""The viewer layouts plot fields that exist, on topics the system publishes."""

import json
from pathlib import Path
import xml.etree.ElementTree as ElementTree

from piezo_force_control.evaluation.bag import typestore
from piezo_force_control.messages import topics
import pytest

VIEWERS = Path(__file__).resolve().parents[1] / 'config' / 'viewers'
TYPES = {'/' + t.name.lstrip('/'): t.type for t in topics.documented()}


def _field_type(msgtype, path):
    """Return the type of the field ``path`` (a list of names) of ``msgtype``, or None."""
    store = typestore()
    for name in path:
        fields = dict((field[0], field[1]) for field in store.fielddefs[msgtype][1])
        if name not in fields:
            return None
        kind, detail = fields[name]
        msgtype = detail if kind == 2 else detail[0]  # NAME: a message, BASE: (primitive, 0)
    return msgtype


def _split(series, separator):
    """Split ``/topic/name<sep>field<sep>field`` at the longest system topic that prefixes it."""
    for topic in sorted(TYPES, key=len, reverse=True):
        if series.startswith(topic + separator):
            return topic, series[len(topic) + 1:].split(separator)
    raise AssertionError(f'{series}: not on a topic of piezo_force_control.messages.topics')


def _check(series, separator):
    topic, path = _split(series, separator)
    kind = _field_type(TYPES[topic], path)
    assert kind is not None, f'{series}: {TYPES[topic]} has no field {".".join(path)}'
    assert kind == 'float64', f'{series}: {kind} is not a float64'


def test_plotjuggler_layout_plots_float_fields_of_system_topics():
    root = ElementTree.parse(VIEWERS / 'plotjuggler.xml').getroot()
    curves = [curve.get('name') for curve in root.iter('curve')]
    assert len(curves) >= 7
    for curve in curves:
        _check(curve, '/')
    for plugin in root.iter('plugin'):
        assert plugin.find('use_header_stamp').get('value') == 'true'


def test_foxglove_layout_plots_float_fields_on_header_stamps():
    layout = json.loads((VIEWERS / 'foxglove.json').read_text())
    paths = [path for panel in layout['configById'].values() for path in panel['paths']]
    assert len(paths) >= 7
    for path in paths:
        _check(path['value'], '.')
        topic, _ = _split(path['value'], '.')
        stamped = TYPES[topic] != 'std_msgs/msg/Float64'
        assert path['timestampMethod'] == ('headerStamp' if stamped else 'receiveTime')


@pytest.mark.parametrize('series', ['/force/wrench/force/w', '/position/data'])
def test_a_wrong_field_or_topic_is_caught(series):
    with pytest.raises(AssertionError):
        _check(series, '/')
