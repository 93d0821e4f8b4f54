"""The parameter tables of the device-side nodes: stage bridge, excitation, bag recorder."""

from __future__ import annotations

from piezo_force_control.params.spec import p as _p, ParamSpec

ZSTD_LEVELS = (1, 19)
"""zstd levels of ``bag_recorder``'s ``compression_level``: fastest .. smallest."""
ZSTD_LEVEL = 6
"""Its default: on the loop's bags higher levels gain little for much more CPU."""


BRIDGE: tuple[ParamSpec, ...] = (
    # stage_bridge (piezo_force_control/hardware/, nodes/bridge_node.py): a real or emulated
    # stage in real time.
    _p('driver', 'pi_gcs', '', 'Stage driver: pi_gcs (PI GCS controller over TCP), sim (the '
       'simulated plant in real time, in process); pi_gcs+netft: force from a Net F/T RDT '
       'stream',
       choices=('pi_gcs', 'sim', 'pi_gcs+netft'), read_only=True),
    _p('control_rate', 1000.0, 'Hz', 'Wall-clock loop rate: one sample read, published and one '
       'voltage written per period', low=1.0, high=20000.0, read_only=True),
    _p('axis', 'z', '', 'Axis of the `force` WrenchStamped that carries the contact force',
       choices=('x', 'y', 'z'), read_only=True),
    _p('frame_id', 'piezo_tip', '', 'frame_id of the force and joint_states headers',
       read_only=True),
    _p('joint_name', 'piezo_axis', '', 'Name of the stage axis in joint_states',
       read_only=True),
    _p('voltage_min', -20.0, 'V', 'Lowest voltage the bridge applies; must lie inside the '
       "device's output range", read_only=True),
    _p('voltage_max', 120.0, 'V', 'Highest voltage the bridge applies; must lie inside the '
       "device's output range", read_only=True),
    _p('safe_voltage', -20.0, 'V', 'Voltage on start, on shutdown, on a device error and when '
       'no fresh command arrives (default: full retract); inside [voltage_min, voltage_max]',
       read_only=True),
    _p('command_timeout', 0.05, 's', 'Watchdog: a command older than this (receipt time) is '
       'replaced by safe_voltage', low=0.0, low_open=True, high=10.0, read_only=True),
    _p('transport_delay', 0, 'periods', 'Command gate: 0 applies the newest command as soon as '
       'it is in (the delay jitters with its latency); D >= 1 applies, at each period, the '
       'command answering the sample read D periods before, exactly, and holds the last one '
       'when it has not come (counted as missed); set it to the controller\'s transport_delay',
       low=0, high=10, read_only=True),
    _p('duration', 0.0, 's', 'Leave with exit code 0 after this wall time (0: run until a '
       'signal)', low=0.0, read_only=True),
    _p('startup_subscribers', 0, '', 'Hold the safe voltage and publish nothing until force '
       'and joint_states have this many subscribers each (0: start at once); duration counts '
       'from then', low=0, high=100, read_only=True),
    _p('wait_for_recorder', False, '', 'Also hold until bag_recorder reports ready on '
       'recorder/recorded_time (every topic it records matched to its publishers), so that '
       'the bag has every message from the first sample on', read_only=True),
    _p('reconnect_attempts', 0, '', 'Reconnections tried after a lost connection before the '
       'node exits with code 4 (0: exit at once)', low=0, high=1000, read_only=True),
    _p('reconnect_period', 0.5, 's', 'Wait before each reconnection attempt', low=0.0,
       high=60.0, read_only=True),
    _p('host', '127.0.0.1', '', 'pi_gcs: address of the controller', read_only=True),
    _p('port', 50000, '', 'pi_gcs: TCP port of the controller (PI: 50000)', low=1, high=65535,
       read_only=True),
    _p('connect_timeout', 2.0, 's', 'pi_gcs: longest wait for the TCP connection', low=0.0,
       low_open=True, high=60.0, read_only=True),
    _p('reply_timeout', 0.2, 's', 'pi_gcs: longest wait for an answer (then the connection '
       'counts as lost)', low=0.0, low_open=True, high=60.0, read_only=True),
    _p('stage_axis', '1', '', 'pi_gcs: GCS axis identifier; must be one of SAI?',
       read_only=True),
    _p('output_channel', 1, '', 'pi_gcs: piezo output channel of the axis (VMI?/VMA?)',
       low=1, high=64, read_only=True),
    _p('position_unit', 'um', '', 'pi_gcs: position unit the controller must report (PUN?)',
       choices=('um', 'nm', 'mm', 'm'), read_only=True),
    _p('force_channel', 1, '', 'pi_gcs: analog input line of the force sensor (TAV?)', low=1,
       high=64, read_only=True),
    _p('force_gain', 0.1, 'N/V', 'pi_gcs: force = force_gain * TAV? + force_offset',
       read_only=True),
    _p('force_offset', 0.0, 'N', 'pi_gcs: force at 0 V on the analog input', read_only=True),
    _p('netft.host', '127.0.0.1', '', '+netft: address of the Net F/T sensor', read_only=True),
    _p('netft.port', 49152, '', '+netft: RDT UDP port (ATI: 49152)', low=1, high=65535,
       read_only=True),
    _p('netft.axis', 'z', '', '+netft: sensor force component that is the contact force',
       choices=('x', 'y', 'z'), read_only=True),
    _p('netft.counts_per_force', 1000000.0, 'counts/N', '+netft: calibration of the RDT '
       'counts (netftapi2.xml cfgcpf)', low=0.0, low_open=True, read_only=True),
    _p('netft.bias', 0.0, 'N', '+netft: force subtracted from the sensor value',
       read_only=True),
    _p('netft.max_age', 0.01, 's', '+netft: a force older than this is stale and the sample is '
       'not published', low=0.0, low_open=True, high=10.0, read_only=True),
    _p('sim.params_file', '', '', 'sim: plant_sim params file of the simulated stage (empty: '
       "plant_sim's defaults at 10 kHz)", read_only=True),
)


EXCITE: tuple[ParamSpec, ...] = (
    _p('excite.sine_duration', 3.0, 's', 'Excitation: decaying sine (hysteresis loops) duration',
       low=0.0, high=3600.0),
    _p('excite.sine_frequency', 1.0, 'Hz', 'Excitation: decaying sine frequency (keep it far '
       'below the resonance: quasi-static)', low=0.0, low_open=True, high=100.0),
    _p('excite.sine_final_fraction', 0.1, '', 'Excitation: sine amplitude at its end as a '
       'fraction of the half span (linear decay)', low=0.0, high=1.0),
    _p('excite.step_duration', 0.2, 's', 'Excitation: duration of the steps', low=0.0,
       high=3600.0),
    _p('excite.step_hold', 0.025, 's', 'Excitation: hold time of each step level', low=0.0,
       low_open=True),
    _p('excite.step_amplitude', 10.0, 'V', 'Excitation: step half height around '
       'excite.dynamic_offset', low=0.0),
    _p('excite.dynamic_offset', 50.0, 'V', 'Excitation: voltage the steps and the chirp are '
       'centred on'),
    _p('excite.chirp_duration', 1.0, 's', 'Excitation: logarithmic chirp (dynamics) duration',
       low=0.0, high=3600.0),
    _p('excite.chirp_start', 20.0, 'Hz', 'Excitation: chirp start frequency', low=0.0,
       low_open=True),
    _p('excite.chirp_stop', 2000.0, 'Hz', 'Excitation: chirp stop frequency (above the '
       'resonance, below control_rate / 2)', low=0.0, low_open=True),
    _p('excite.chirp_amplitude', 5.0, 'V', 'Excitation: chirp amplitude', low=0.0),
    _p('excite.command_subscribers', 1, '', 'Excitation: subscribers `command` needs (the plant, '
       '+1 for a recorder) before the first sample is answered; earlier samples are dropped, '
       'so a recording starts with the excitation', low=0, high=100, read_only=True),
    _p('excite.force_limit', 1.0, 'N', 'Excitation: measured force above which the excitation '
       'latches voltage_min (full retract) for the rest of the run', low=0.0, low_open=True),
)


def recorder_specs() -> tuple[ParamSpec, ...]:
    """Return the recorder's table (its ``topics`` default: every recorded topic, extensions')."""
    from piezo_force_control.messages import topics
    return (
        _p('bag_path', '', '', 'Output bag folder (required; must not exist yet)', read_only=True),
        _p('storage', 'mcap', '', 'rosbag2 storage plugin', choices=('mcap', 'sqlite3'),
           read_only=True),
        _p('compression', 'zstd', '', 'MCAP chunk compression (zstd: the MCAP chunk compression '
           "rosbag2's zstd presets write, at compression_level; none: uncompressed); sqlite3 "
           'bags are not compressed',
           choices=('zstd', 'none'), read_only=True),
        _p('compression_level', ZSTD_LEVEL, '', 'zstd level of the MCAP chunks: '
           f'{ZSTD_LEVELS[0]} (fastest) to {ZSTD_LEVELS[1]} (smallest); the compressing runs '
           "in the recorder's writer thread", low=ZSTD_LEVELS[0], high=ZSTD_LEVELS[1],
           read_only=True),
        _p('topics', [t.name for t in topics.recorded()], '', 'Topics to record: names of '
           "piezo_force_control.messages.topics (relative ones resolved in the node's "
           "namespace) or 'name:package/msg/Type'", read_only=True),
        _p('qos_depth', 1000, 'messages', 'History depth of the subscriptions; keep it above '
           "the plant's recorder_window + progress_every", low=1, high=100000, read_only=True),
        _p('progress_every', 10, 'steps', 'Publish recorder/recorded_time every this many '
           'recorded steps', low=1, high=100000, read_only=True),
        _p('progress_period', 0.1, 's', 'Heartbeat period of recorder/recorded_time (wall '
           'time)', low=0.001, high=10.0, read_only=True),
        _p('flush_period', 0.5, 's', 'Wall time between two flushes to disk, what a SIGKILL '
           'loses at most (0: flush only at close)', low=0.0, high=3600.0, read_only=True),
        _p('batch_delay', 0.002, 's', 'Wait after a wake-up before taking the queued '
           'messages, so that one wake-up takes every message of a step or several (0: take '
           'at once, one wake-up per message); keep it well below the time of the plant\'s '
           'recorder_window steps', low=0.0, high=0.1, read_only=True),
        _p('stamp', 'step', '', 'Bag timestamps: step (sim time of the lockstep step of the '
           'message, from the force header stamps) or receipt (node clock when taken)',
           choices=('step', 'receipt'), read_only=True),
        _p('scenario', '', '', 'Scenario name written into the bag metadata (custom_data)',
           read_only=True),
        _p('controller', '', '', 'Controller name written into the bag metadata (custom_data)',
           read_only=True),
        _p('truth_from_measured', False, '', "The plant's sensors are exact (bringup sets it "
           'from the params files): sim/contact_force and sim/joint_states would repeat force '
           'and joint_states, so they are not recorded, and the custom metadata says '
           'ground_truth: measured (evaluate reads the truth from force and joint_states)',
           read_only=True),
        _p('wait_for_controller', False, '', 'Report ready (recorded_time) only once '
           "force_controller's mode and setpoint are in the bag metadata (at most 10 s), so "
           'that a short lockstep run cannot end before', read_only=True),
    )
