"""A fake BlueZ for the daemon's BLE tests: owns ``org.bluez`` on a private bus and exports
the objects of BlueZ's documented D-Bus API (doc/org.bluez.Adapter.rst, Device.rst,
GattService.rst, GattCharacteristic.rst in the BlueZ tree) that a GATT central uses:

- ``/`` ``org.freedesktop.DBus.ObjectManager`` (dbus-fast provides GetManagedObjects and
  InterfacesAdded/Removed for exported objects);
- ``/org/bluez/hci0`` ``org.bluez.Adapter1``: StartDiscovery, StopDiscovery,
  SetDiscoveryFilter, RemoveDevice; Discovering;
- ``/org/bluez/hci0/dev_XX_..`` ``org.bluez.Device1``: Connect, Disconnect; Address, UUIDs,
  Connected, ServicesResolved, ...; a device appears when discovery starts (it "advertises");
- ``.../service000a`` ``org.bluez.GattService1`` and ``.../service000a/char000b`` (frames,
  notify) and ``char000d`` (identity, read) ``org.bluez.GattCharacteristic1``: StartNotify,
  StopNotify, ReadValue; ``Value`` changes are sent as PropertiesChanged, which is how BlueZ
  delivers notifications to a StartNotify client.

Each node streams the frames of its file (written by the Rust test: records of u32 end sample
counter, u16 length, wire bytes) as notifications at sensor pace, its clock starting at the
first StartNotify. A node keeps counting while the link is down, so frames due then are lost
and the daemon must measure the gap. Faults per node (JSON): ``disconnect_at_s`` /
``disconnect_for_s`` (link drops, Connect fails while away), ``inject`` (extra bad
notifications before given frame indices).

Usage: ``python fake_bluez.py plan.json`` with DBUS_SYSTEM_BUS_ADDRESS set. Writes
``plan["ready"]`` once the name is owned and ``plan["result"]`` (JSON) when every node has
sent all its frames or on SIGTERM.
"""

import asyncio
import json
import os
import signal
import struct
import sys
import time

from dbus_fast import BusType, DBusError, Variant
from dbus_fast.aio import MessageBus
from dbus_fast.service import PropertyAccess, ServiceInterface, dbus_property, method, signal as dbus_signal  # noqa: F401

SERVICE_UUID = "ca790001-1fb2-4ba1-8318-5824c67bcd15"
FRAMES_UUID = "ca790002-1fb2-4ba1-8318-5824c67bcd15"
IDENTITY_UUID = "ca790003-1fb2-4ba1-8318-5824c67bcd15"


def load_frames(path):
    frames = []
    with open(path, "rb") as f:
        data = f.read()
    i = 0
    while i < len(data):
        end_sample, n = struct.unpack_from("<IH", data, i)
        i += 6
        frames.append((end_sample, data[i : i + n]))
        i += n
    return frames


class Adapter(ServiceInterface):
    def __init__(self, fake):
        super().__init__("org.bluez.Adapter1")
        self.fake = fake
        self._discovering = False

    @method()
    def StartDiscovery(self):
        self.fake.calls.append("StartDiscovery")
        self._discovering = True
        self.emit_properties_changed({"Discovering": True})
        self.fake.advertise()

    @method()
    def StopDiscovery(self):
        self.fake.calls.append("StopDiscovery")
        if not self._discovering:
            raise DBusError("org.bluez.Error.Failed", "No discovery started")
        self._discovering = False
        self.emit_properties_changed({"Discovering": False})

    @method()
    def SetDiscoveryFilter(self, properties: "a{sv}"):
        self.fake.calls.append("SetDiscoveryFilter")

    @method()
    def GetDiscoveryFilters(self) -> "as":
        return ["UUIDs", "RSSI", "Pathloss", "Transport", "DuplicateData"]

    @method()
    def RemoveDevice(self, device: "o"):
        self.fake.calls.append("RemoveDevice")

    @dbus_property(access=PropertyAccess.READ)
    def Address(self) -> "s":
        return "00:AA:01:02:03:04"

    @dbus_property(access=PropertyAccess.READ)
    def AddressType(self) -> "s":
        return "public"

    @dbus_property(access=PropertyAccess.READ)
    def Name(self) -> "s":
        return "fake-hci0"

    @dbus_property(access=PropertyAccess.READ)
    def Alias(self) -> "s":
        return "fake-hci0"

    @dbus_property(access=PropertyAccess.READ)
    def Powered(self) -> "b":
        return True

    @dbus_property(access=PropertyAccess.READ)
    def Discovering(self) -> "b":
        return self._discovering

    @dbus_property(access=PropertyAccess.READ)
    def UUIDs(self) -> "as":
        return []


class Device(ServiceInterface):
    def __init__(self, node):
        super().__init__("org.bluez.Device1")
        self.node = node
        self.connected = False
        self.resolved = False

    def set_link(self, up):
        self.connected = up
        self.resolved = up
        self.emit_properties_changed({"Connected": up})
        self.emit_properties_changed({"ServicesResolved": up})

    @method()
    async def Connect(self):
        n = self.node
        n.connect_calls += 1
        if n.away():
            raise DBusError("org.bluez.Error.Failed", "le-connection-abort-by-local")
        if not self.connected:
            self.connected = True
            self.emit_properties_changed({"Connected": True})
            await asyncio.sleep(0.02)
            self.resolved = True
            self.emit_properties_changed({"ServicesResolved": True})

    @method()
    def Disconnect(self):
        self.node.disconnect_calls += 1
        if self.connected:
            self.node.frames_char.stop()
            self.set_link(False)

    @dbus_property(access=PropertyAccess.READ)
    def Address(self) -> "s":
        return self.node.address

    @dbus_property(access=PropertyAccess.READ)
    def AddressType(self) -> "s":
        return "random"

    @dbus_property(access=PropertyAccess.READ)
    def Name(self) -> "s":
        return self.node.name

    @dbus_property(access=PropertyAccess.READ)
    def Alias(self) -> "s":
        return self.node.name

    @dbus_property(access=PropertyAccess.READ)
    def Adapter(self) -> "o":
        return "/org/bluez/hci0"

    @dbus_property(access=PropertyAccess.READ)
    def UUIDs(self) -> "as":
        return self.node.uuids

    @dbus_property(access=PropertyAccess.READ)
    def Connected(self) -> "b":
        return self.connected

    @dbus_property(access=PropertyAccess.READ)
    def ServicesResolved(self) -> "b":
        return self.resolved

    @dbus_property(access=PropertyAccess.READ)
    def Paired(self) -> "b":
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Trusted(self) -> "b":
        return False

    @dbus_property(access=PropertyAccess.READ)
    def Blocked(self) -> "b":
        return False

    @dbus_property(access=PropertyAccess.READ)
    def LegacyPairing(self) -> "b":
        return False

    @dbus_property(access=PropertyAccess.READ)
    def RSSI(self) -> "n":
        return -60


class GattService(ServiceInterface):
    def __init__(self, node, uuid):
        super().__init__("org.bluez.GattService1")
        self.node = node
        self.uuid = uuid

    @dbus_property(access=PropertyAccess.READ)
    def UUID(self) -> "s":
        return self.uuid

    @dbus_property(access=PropertyAccess.READ)
    def Primary(self) -> "b":
        return True

    @dbus_property(access=PropertyAccess.READ)
    def Device(self) -> "o":
        return self.node.path


class Characteristic(ServiceInterface):
    def __init__(self, node, uuid, service_path, flags, value=b""):
        super().__init__("org.bluez.GattCharacteristic1")
        self.node = node
        self.uuid = uuid
        self.service_path = service_path
        self.flags = flags
        self.value = value
        self.notifying = False

    def stop(self):
        if self.notifying:
            self.notifying = False
            self.emit_properties_changed({"Notifying": False})

    def notify(self, value):
        self.value = value
        self.emit_properties_changed({"Value": value})

    @method()
    def StartNotify(self):
        if "notify" not in self.flags:
            raise DBusError("org.bluez.Error.NotSupported", "Operation is not supported")
        if not self.node.device.connected:
            raise DBusError("org.bluez.Error.Failed", "Not connected")
        self.node.start_notify_calls += 1
        # A node's first notification after the CCCD write goes out at a later connection
        # event (7.5 ms or more). bluer subscribes to the Value signal only after StartNotify
        # returns, so a value emitted in between is lost (README, known limits); 100 ms keeps
        # that window out of the tests on a loaded machine.
        self.node.listen_from = time.monotonic() + 0.1
        if not self.notifying:
            self.notifying = True
            self.emit_properties_changed({"Notifying": True})
            self.node.subscribed()

    @method()
    def StopNotify(self):
        self.stop()

    @method()
    def ReadValue(self, options: "a{sv}") -> "ay":
        if "read" not in self.flags:
            raise DBusError("org.bluez.Error.NotPermitted", "Read not permitted")
        if not self.node.device.connected:
            raise DBusError("org.bluez.Error.Failed", "Not connected")
        self.node.identity_reads += 1
        return self.value

    @method()
    def WriteValue(self, value: "ay", options: "a{sv}"):
        raise DBusError("org.bluez.Error.NotPermitted", "Write not permitted")

    @dbus_property(access=PropertyAccess.READ)
    def UUID(self) -> "s":
        return self.uuid

    @dbus_property(access=PropertyAccess.READ)
    def Service(self) -> "o":
        return self.service_path

    @dbus_property(access=PropertyAccess.READ)
    def Value(self) -> "ay":
        return self.value

    @dbus_property(access=PropertyAccess.READ)
    def Notifying(self) -> "b":
        return self.notifying

    @dbus_property(access=PropertyAccess.READ)
    def Flags(self) -> "as":
        return self.flags


class Node:
    def __init__(self, fake, spec):
        self.fake = fake
        self.spec = spec
        self.address = spec["address"]
        self.name = spec.get("name", "tire-node")
        self.uuids = spec.get("uuids", [SERVICE_UUID])
        service_uuid = spec.get("service_uuid", self.uuids[0] if self.uuids else SERVICE_UUID)
        self.path = "/org/bluez/hci0/dev_" + self.address.replace(":", "_")
        self.frames = load_frames(spec["frames"]) if spec.get("frames") else []
        self.rate = float(spec.get("rate_hz", 8000))
        self.device = Device(self)
        self.service_path = self.path + "/service000a"
        self.service = GattService(self, service_uuid)
        self.frames_char = Characteristic(self, FRAMES_UUID, self.service_path, ["notify"])
        self.identity_char = Characteristic(
            self, IDENTITY_UUID, self.service_path, ["read"], bytes.fromhex(spec.get("identity", ""))
        )
        self.advertised = False
        self.t0 = None
        self.listen_from = 0.0
        self.away_from = None
        self.away_until = None
        self.connect_calls = 0
        self.disconnect_calls = 0
        self.start_notify_calls = 0
        self.identity_reads = 0
        self.sent_frames = 0
        self.sent_bytes = 0
        self.injected = []
        self.lost = []  # [first_end_sample, last_end_sample] of frames due while unsubscribed
        self.dropped_ns = None
        self.returned_ns = None
        self.resubscribed_ns = None
        self.done = not self.frames

    def export(self, bus):
        bus.export(self.path, self.device)
        bus.export(self.service_path, self.service)
        bus.export(self.service_path + "/char000b", self.frames_char)
        bus.export(self.service_path + "/char000d", self.identity_char)

    def away(self):
        now = time.monotonic()
        return self.away_from is not None and self.away_from <= now < self.away_until

    def subscribed(self):
        if self.t0 is None:
            self.t0 = self.listen_from
            asyncio.get_running_loop().create_task(self.stream())
        elif self.returned_ns is not None and self.resubscribed_ns is None:
            self.resubscribed_ns = time.monotonic_ns()

    async def stream(self):
        first_end = self.frames[0][0] - 1 if self.frames else 0
        inject = {int(k): v for k, v in self.spec.get("inject", {}).items()}
        cut_at = self.spec.get("disconnect_at_s")
        cut_for = self.spec.get("disconnect_for_s", 0.0)
        in_loss = False
        for i, (end_sample, wire) in enumerate(self.frames):
            due = self.t0 + (end_sample - first_end) / self.rate
            delay = due - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            if cut_at is not None and self.away_from is None and (end_sample - first_end) / self.rate >= cut_at:
                self.away_from = time.monotonic()
                self.away_until = self.away_from + cut_for
                self.dropped_ns = time.monotonic_ns()
                self.frames_char.stop()
                self.device.set_link(False)
                asyncio.get_running_loop().call_later(cut_for, self.mark_returned)
            if i in inject:
                for bad in inject[i]:
                    value = bytes.fromhex(bad) if isinstance(bad, str) else bytes([0x55]) * int(bad)
                    if self.frames_char.notifying:
                        self.frames_char.notify(value)
                        self.injected.append(len(value))
            if (
                self.frames_char.notifying
                and self.device.connected
                and time.monotonic() >= self.listen_from
            ):
                self.frames_char.notify(wire)
                self.sent_frames += 1
                self.sent_bytes += len(wire)
                in_loss = False
            else:
                # Runs of frames due while nobody listened: [first, last] end sample counter.
                if not in_loss:
                    self.lost.append([end_sample, end_sample])
                    in_loss = True
                self.lost[-1][1] = end_sample
        self.done = True
        self.fake.maybe_finish()

    def mark_returned(self):
        self.returned_ns = time.monotonic_ns()

    def result(self):
        return {
            "address": self.address,
            "connect_calls": self.connect_calls,
            "disconnect_calls": self.disconnect_calls,
            "start_notify_calls": self.start_notify_calls,
            "identity_reads": self.identity_reads,
            "sent_frames": self.sent_frames,
            "sent_bytes": self.sent_bytes,
            "injected": self.injected,
            "lost_end_samples": self.lost,
            "dropped_ns": self.dropped_ns,
            "returned_ns": self.returned_ns,
            "resubscribed_ns": self.resubscribed_ns,
            "done": self.done,
        }


class Fake:
    def __init__(self, plan):
        self.plan = plan
        self.calls = []
        self.bus = None
        self.nodes = [Node(self, s) for s in plan["nodes"]]
        self.finished = asyncio.Event()

    def advertise(self):
        # A node becomes known to BlueZ when discovery first hears its advertisement.
        for n in self.nodes:
            if not n.advertised:
                n.advertised = True
                n.export(self.bus)

    def maybe_finish(self):
        if all(n.done for n in self.nodes if n.frames):
            self.write_result()
            self.finished.set()

    def write_result(self):
        tmp = self.plan["result"] + ".tmp"
        with open(tmp, "w") as f:
            json.dump({"calls": self.calls, "nodes": [n.result() for n in self.nodes]}, f)
        os.replace(tmp, self.plan["result"])

    async def main(self):
        self.bus = await MessageBus(bus_type=BusType.SYSTEM).connect()
        self.bus.export("/org/bluez/hci0", Adapter(self))
        # Nodes BlueZ already knows (e.g. from an earlier scan) are there from the start.
        if self.plan.get("known_at_start"):
            self.advertise()
        await self.bus.request_name("org.bluez")
        with open(self.plan["ready"], "w") as f:
            f.write("ready\n")
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        loop.add_signal_handler(signal.SIGTERM, stop.set)
        loop.add_signal_handler(signal.SIGINT, stop.set)
        waiter = asyncio.ensure_future(stop.wait())
        done = asyncio.ensure_future(self.finished.wait())
        await asyncio.wait([waiter, done], return_when=asyncio.FIRST_COMPLETED)
        # Keep serving until told to stop, so the daemon sees silence, not a vanished BlueZ.
        await waiter
        self.write_result()


if __name__ == "__main__":
    with open(sys.argv[1]) as f:
        plan = json.load(f)
    asyncio.run(Fake(plan).main())
