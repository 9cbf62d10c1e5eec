"""Prints every friction estimate tire-daemon publishes (Python, PyPI iceoryx2==0.10.0).

Terminal 1:  cargo run -p tire-daemon -- --demo --quiet
Terminal 2:  PYTHONPATH=python python examples/subscriber.py [SERVICE]

It sleeps on the daemon's event service and wakes when an estimate is published. Needs only
``pip install iceoryx2==0.10.0`` (``tirefriction.ipc`` is pure Python).
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import iceoryx2 as iox2


def load_ipc():
    try:
        from tirefriction import ipc

        return ipc
    except ImportError:
        # Source tree without the compiled extension: load the pure-Python module directly.
        path = pathlib.Path(__file__).resolve().parents[1] / "python" / "tirefriction" / "ipc.py"
        spec = importlib.util.spec_from_file_location("tirefriction_ipc", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module


def main() -> None:
    ipc = load_ipc()
    service = sys.argv[1] if len(sys.argv) > 1 else ipc.SERVICE_NAME
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    subscriber = ipc.subscribe(node, service)
    listener = ipc.listen(node, service)
    print(f"waiting for estimates on {service!r} (Ctrl-C to stop)")
    try:
        while True:
            listener.timed_wait(iox2.Duration.from_millis(500))
            for e in ipc.receive_all(subscriber):
                print(
                    f"wheel {e.wheel} #{e.sequence:<5} t {e.sensor_time_s:8.3f} s  "
                    f"{e.speed_mps * 3.6:5.1f} km/h  mu {e.mu:.3f}  conf {e.confidence:.2f}  "
                    f"{','.join(e.flag_names)}"
                )
    except KeyboardInterrupt:
        pass


if __name__ == "__main__":
    main()
