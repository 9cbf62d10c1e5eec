"""Subscribe to ``tire-daemon``'s friction estimates over iceoryx2 shared memory.

Pure Python: needs only the official PyPI client ``iceoryx2==0.10.0`` (the same release as
the daemon's Rust crate), not the compiled ``tirefriction`` module. The ctypes structures
mirror ``crates/tire-bus/src/payload.rs`` field for field and return the same
``type_name()``; the service settings below are the daemon's (``payload::qos``), because
iceoryx2 refuses to open a service with weaker settings and a subscriber left at the default
buffer of 2 silently loses estimates. ``docs/ipc.md`` documents the layout.

Example::

    import iceoryx2 as iox2
    from tirefriction import ipc

    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    subscriber = ipc.subscribe(node)
    listener = ipc.listen(node)
    while True:
        listener.timed_wait(iox2.Duration.from_millis(500))
        for estimate in ipc.receive_all(subscriber):
            print(estimate.wheel, estimate.mu, estimate.valid)
"""

from __future__ import annotations

import ctypes
from typing import List, Optional

__all__ = [
    "SERVICE_NAME",
    "STATUS_SERVICE_NAME",
    "MAX_WHEELS",
    "SUBSCRIBER_BUFFER_SIZE",
    "HISTORY_SIZE",
    "SUBSCRIBER_MAX_BORROWED_SAMPLES",
    "MAX_SUBSCRIBERS",
    "MAX_PUBLISHERS",
    "MAX_NODES",
    "STATUS_BUFFER_SIZE",
    "STATUS_HISTORY_SIZE",
    "MAX_LISTENERS",
    "MAX_NOTIFIERS",
    "EVENT_ID_MAX_VALUE",
    "EVENT_ESTIMATE",
    "EVENT_STATUS",
    "Flags",
    "SourceState",
    "EstimatePayload",
    "WheelStatus",
    "DaemonStatus",
    "subscribe",
    "subscribe_status",
    "listen",
    "receive_all",
]

#: Default estimate service (publish-subscribe and event service of the same name).
SERVICE_NAME = "tire/friction"
#: Default status service.
STATUS_SERVICE_NAME = "tire/friction/status"
#: Wheel slots in :class:`DaemonStatus`.
MAX_WHEELS = 4

# Quality of service, identical to crates/tire-bus/src/payload.rs `qos`.
SUBSCRIBER_BUFFER_SIZE = 64
HISTORY_SIZE = 28
SUBSCRIBER_MAX_BORROWED_SAMPLES = 4
MAX_SUBSCRIBERS = 16
MAX_PUBLISHERS = 1
MAX_NODES = 20
STATUS_BUFFER_SIZE = 20
STATUS_HISTORY_SIZE = 1
MAX_LISTENERS = 16
MAX_NOTIFIERS = 2
EVENT_ID_MAX_VALUE = 2
#: Event id notified after each estimate.
EVENT_ESTIMATE = 1
#: Event id notified after each status.
EVENT_STATUS = 2


class Flags:
    """Bits of :attr:`EstimatePayload.flags` (stable IPC values).

    The low 16 bits are those of the Rust ``tire_nn::EstimateFlags`` (and of
    ``tirefriction.EstimateFlag``); ``STALE`` is the daemon's own.
    """

    VALID = 1 << 0
    OUT_OF_DOMAIN = 1 << 1
    SATURATED = 1 << 2
    CLIPPED = 1 << 3
    GAP = 1 << 4
    NO_SPEED = 1 << 5
    NON_FINITE = 1 << 6
    LOW_CONFIDENCE = 1 << 7
    EXTERNAL_SPEED = 1 << 8
    NO_PERIOD = 1 << 9
    SENSOR_FAULT = 1 << 10
    IMPLAUSIBLE_PERIOD = 1 << 11
    UNCALIBRATED = 1 << 12
    UNVERIFIED_PERIOD = 1 << 13
    STALE = 1 << 16

    #: Names in bit order: the Rust ``tire_nn::EstimateFlags`` names (the spelling of
    #: ``tirefriction.EstimateFlag`` and of the recordings' ``flag_names``), then ``STALE``.
    NAMES = (
        (VALID, "VALID"),
        (OUT_OF_DOMAIN, "OUT_OF_DOMAIN"),
        (SATURATED, "SATURATED"),
        (CLIPPED, "CLIPPED"),
        (GAP, "GAP"),
        (NO_SPEED, "NO_SPEED"),
        (NON_FINITE, "NON_FINITE"),
        (LOW_CONFIDENCE, "LOW_CONFIDENCE"),
        (EXTERNAL_SPEED, "EXTERNAL_SPEED"),
        (NO_PERIOD, "NO_PERIOD"),
        (SENSOR_FAULT, "SENSOR_FAULT"),
        (IMPLAUSIBLE_PERIOD, "IMPLAUSIBLE_PERIOD"),
        (UNCALIBRATED, "UNCALIBRATED"),
        (UNVERIFIED_PERIOD, "UNVERIFIED_PERIOD"),
        (STALE, "STALE"),
    )

    @classmethod
    def names(cls, bits: int) -> List[str]:
        """Names of the flags set in ``bits``."""
        return [name for bit, name in cls.NAMES if bits & bit]


class SourceState:
    """Values of :attr:`WheelStatus.source_state`."""

    UNUSED = 0
    CONNECTING = 1
    STREAMING = 2
    DISCONNECTED = 3
    FINISHED = 4
    FAILED = 5
    # BLE sources (docs/ipc.md): looking for the node, Connect under way, link up and being
    # set up, subscribed with no notification yet; the first notification makes it STREAMING.
    SCANNING = 6
    BLE_CONNECTING = 7
    BLE_CONNECTED = 8
    NOTIFYING = 9


class EstimatePayload(ctypes.Structure):
    """One estimate: one contact-patch pass (tire revolution) of one wheel. 64 bytes."""

    _fields_ = [
        ("sensor_time_ns", ctypes.c_uint64),
        ("monotonic_ns", ctypes.c_uint64),
        ("sequence", ctypes.c_uint64),
        ("wheel", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("mu", ctypes.c_float),
        ("confidence", ctypes.c_float),
        ("speed_mps", ctypes.c_float),
        ("strain_peak_ue", ctypes.c_float),
        ("contact_length_m", ctypes.c_float),
        ("accel_pp_mps2", ctypes.c_float),
        ("sigma_mps2", ctypes.c_float),
        ("reserved", ctypes.c_uint32),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust payload's ``#[type_name]``: iceoryx2 matches services by it (the name
        the layout was first published under, kept so that subscribers stay compatible)."""
        return "tire_friction::FrictionEstimate::v1"

    @property
    def valid(self) -> bool:
        """True when :attr:`Flags.VALID` is set: μ may be used."""
        return bool(self.flags & Flags.VALID)

    @property
    def sensor_time_s(self) -> float:
        """Sensor time of the contact-patch entry, s."""
        return self.sensor_time_ns * 1e-9

    @property
    def flag_names(self) -> List[str]:
        """Names of the set flags."""
        return Flags.names(self.flags)

    def copy(self) -> "EstimatePayload":
        """A copy that outlives the iceoryx2 sample it was read from."""
        out = EstimatePayload()
        ctypes.pointer(out)[0] = self
        return out

    def __repr__(self) -> str:
        return (
            f"EstimatePayload(wheel={self.wheel}, seq={self.sequence}, "
            f"t={self.sensor_time_s:.3f}s, mu={self.mu:.3f}, conf={self.confidence:.2f}, "
            f"flags={self.flag_names})"
        )


class WheelStatus(ctypes.Structure):
    """Per-wheel counters and health. 184 bytes (v3: one counter per discard reason).

    ``rejected_frames``: frames decoded intact (included in ``frames``) whose header
    contradicts the daemon configuration (sample rate, wheel position); never fed to the chain.
    ``implausible``: 1 while the received samples gave no contact-patch pass for about 3
    revolution periods (1 s before a period is known): a stuck sensor, a standing wheel, a link
    that cuts every revolution; the last μ must not be trusted. 0 again with the next pass.
    ``cobs_errors`` … ``evicted_streams``: every reason the decoder (or the wheel) discarded a
    block or frame; ``duplicates`` and ``late_frames`` are not in ``frames``.
    ``implausible_periods``: estimates whose revolution period contradicted the wheel's recent
    history (a missed or spurious pass), published with ``IMPLAUSIBLE_PERIOD``, never VALID.
    """

    _fields_ = [
        ("frames", ctypes.c_uint64),
        ("crc_errors", ctypes.c_uint64),
        ("rejected_frames", ctypes.c_uint64),
        ("gaps", ctypes.c_uint64),
        ("missing_samples", ctypes.c_uint64),
        ("passes", ctypes.c_uint64),
        ("bytes", ctypes.c_uint64),
        ("last_estimate_age_ns", ctypes.c_uint64),
        ("last_mu", ctypes.c_float),
        ("source_state", ctypes.c_uint32),
        ("stale", ctypes.c_uint32),
        ("configured", ctypes.c_uint32),
        ("implausible", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("cobs_errors", ctypes.c_uint64),
        ("length_errors", ctypes.c_uint64),
        ("format_errors", ctypes.c_uint64),
        ("duplicates", ctypes.c_uint64),
        ("late_frames", ctypes.c_uint64),
        ("sequence_mismatches", ctypes.c_uint64),
        ("resyncs", ctypes.c_uint64),
        ("discarded_bytes", ctypes.c_uint64),
        ("restarts", ctypes.c_uint64),
        ("foreign_frames", ctypes.c_uint64),
        ("evicted_streams", ctypes.c_uint64),
        ("implausible_periods", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust type's ``#[type_name]``."""
        return "tire_friction::WheelStatus::v3"


class DaemonStatus(ctypes.Structure):
    """The daemon's status (about 10 Hz and on every stale transition). 768 bytes."""

    _fields_ = [
        ("monotonic_ns", ctypes.c_uint64),
        ("sequence", ctypes.c_uint64),
        ("uptime_ns", ctypes.c_uint64),
        ("wheel_count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("wheels", WheelStatus * MAX_WHEELS),
    ]

    @staticmethod
    def type_name() -> str:
        """The Rust payload's ``#[type_name]``."""
        return "tire_friction::DaemonStatus::v3"

    def copy(self) -> "DaemonStatus":
        """A copy that outlives the iceoryx2 sample it was read from."""
        out = DaemonStatus()
        ctypes.pointer(out)[0] = self
        return out


assert ctypes.sizeof(EstimatePayload) == 64 and ctypes.alignment(EstimatePayload) == 8
assert ctypes.sizeof(WheelStatus) == 184 and ctypes.sizeof(DaemonStatus) == 768


def _iox2():
    # Imported lazily so that this module (and its structures) load without iceoryx2.
    import iceoryx2

    return iceoryx2


def _service(node, service_name: str, payload, buffer: int, history: int):
    iox2 = _iox2()
    return (
        node.service_builder(iox2.ServiceName.new(service_name))
        .publish_subscribe(payload)
        .enable_safe_overflow(True)
        .subscriber_max_buffer_size(buffer)
        .history_size(history)
        .subscriber_max_borrowed_samples(SUBSCRIBER_MAX_BORROWED_SAMPLES)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
    )


def subscribe(node, service_name: str = SERVICE_NAME):
    """An iceoryx2 subscriber of the estimate service.

    Its samples' ``payload().contents`` is a :class:`EstimatePayload`. Opens (or creates) the
    service with the daemon's settings, so it may start before or after the daemon.
    """
    service = _service(
        node, service_name, EstimatePayload, SUBSCRIBER_BUFFER_SIZE, HISTORY_SIZE
    )
    return service.subscriber_builder().buffer_size(SUBSCRIBER_BUFFER_SIZE).create()


def subscribe_status(node, service_name: str = STATUS_SERVICE_NAME):
    """An iceoryx2 subscriber of the status service (``payload().contents`` is a
    :class:`DaemonStatus`)."""
    service = _service(
        node, service_name, DaemonStatus, STATUS_BUFFER_SIZE, STATUS_HISTORY_SIZE
    )
    return service.subscriber_builder().buffer_size(STATUS_BUFFER_SIZE).create()


def listen(node, service_name: str = SERVICE_NAME):
    """An iceoryx2 listener on the event service that accompanies ``service_name``: wait on it
    (``timed_wait``) instead of polling the subscriber."""
    iox2 = _iox2()
    event = (
        node.service_builder(iox2.ServiceName.new(service_name))
        .event()
        .max_listeners(MAX_LISTENERS)
        .max_notifiers(MAX_NOTIFIERS)
        .max_nodes(MAX_NODES)
        .event_id_max_value(EVENT_ID_MAX_VALUE)
        .open_or_create()
    )
    return event.listener_builder().create()


def receive_all(subscriber, limit: Optional[int] = None) -> list:
    """Drains ``subscriber``; returns copies of the payloads (the samples are released)."""
    out = []
    while limit is None or len(out) < limit:
        sample = subscriber.receive()
        if sample is None:
            break
        out.append(sample.payload().contents.copy())
        sample.delete()
    return out
