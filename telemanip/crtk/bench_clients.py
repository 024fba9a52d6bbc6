"""The clients of ``telemanip bench --teleop``'s API measurement, in a process of their own.

One client takes control and streams ``servo_cp`` at 1 kHz (a 10 mm circle, 4 s a turn, about
the tip's start), each command stamped with its index; a subscriber of ``setpoint_cp`` notes when
the first setpoint that used each command arrives (its ``command_stamp``). Two more clients, each
a process of its own, read every ``measured_cp``. Prints one JSON object: the latencies from a
command's send to its setpoint's arrival [ms], and what each client sent and received.

Run as ``python -m telemanip.crtk.bench_clients --endpoint E --seconds S``; it imports nothing of
the engine. With ``--listen`` it is instead the listener of ``telemanip bench --teleop``'s scene with
everything on: one subscriber of every key under ``telemanip/``, so each stream the engine offers
(the scope's and the instruments') has somebody to publish to; it prints ``ready`` once subscribed
and, when its stdin closes (or after ``--seconds``), the samples it received by key.
"""

import argparse
import json
import math
import subprocess
import sys
import threading
import time

import zenoh

from telemanip.crtk import keys
from telemanip.crtk.client import Arm
from telemanip.crtk.messages import decode
from telemanip.crtk.zenoh_config import client_config

#: Rate of the servo stream [Hz].
SERVO_RATE_HZ = 1000.0
#: The streamed circle: radius [m] and period [s].
CIRCLE_RADIUS_M, CIRCLE_PERIOD_S = 0.010, 4.0


def _percentile(values: list[float], quantile: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(quantile * len(ordered)) - 1))]


def run_clients(endpoint: str, seconds: float) -> dict:
    """Stream and read for ``seconds`` [s]; the figures (see the module's docstring)."""
    sent_at: dict[int, float] = {}
    arrived: dict[int, float] = {}
    lock = threading.Lock()

    def on_setpoint(sample) -> None:
        stamp = decode(sample.payload.to_bytes()).get("command_stamp")
        if stamp is not None:
            now = time.perf_counter()
            with lock:
                arrived.setdefault(int(stamp), now)

    readers = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "telemanip.crtk.bench_clients",
                "--endpoint",
                endpoint,
                "--seconds",
                f"{seconds + 1:g}",
            ]
            + ["--reader"],
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(2)
    ]
    with Arm(endpoint=endpoint, client_name="bench streamer") as streamer:
        start_tip, _ = streamer.measured_cp()
        streamer.take_control()
        timing = streamer.subscribe("setpoint_cp", on_setpoint)
        time.sleep(0.3)  # the subscriptions reach the engine
        centre = start_tip - [CIRCLE_RADIUS_M, 0.0, 0.0]
        period = 1.0 / SERVO_RATE_HZ
        began = next_send = time.perf_counter()
        index = 0
        while (now := time.perf_counter()) - began < seconds:
            angle = 2.0 * math.pi * (now - began) / CIRCLE_PERIOD_S
            target = centre + [CIRCLE_RADIUS_M * math.cos(angle), CIRCLE_RADIUS_M * math.sin(angle), 0.0]
            sent_at[index] = time.perf_counter()
            streamer.servo_cp(target, stamp=index)
            index += 1
            next_send += period
            pause = next_send - time.perf_counter()
            if pause > 0:
                time.sleep(pause)
            elif pause < -0.05:
                next_send = time.perf_counter()  # fell behind: do not burst to catch up
        wall = time.perf_counter() - began
        time.sleep(0.1)
        timing.undeclare()
        refused = streamer.errors()
        streamer.hold()
    counts = [json.loads(reader.communicate(timeout=30)[0].strip().splitlines()[-1])["received"] for reader in readers]
    with lock:
        latencies = [1e3 * (arrived[k] - sent_at[k]) for k in arrived if k in sent_at]
    return {
        "servo_sent": index,
        "servo_rate_hz": index / wall,
        "setpoints_matched": len(latencies),
        "latency_ms": {
            "p50": _percentile(latencies, 0.5) if latencies else math.nan,
            "p99": _percentile(latencies, 0.99) if latencies else math.nan,
            "max": max(latencies) if latencies else math.nan,
        },
        "measured_cp_received": counts,
        "refused": {f"{e['command']} {e['kind']}": e["count"] for e in refused},
    }


def read_measured_cp(endpoint: str, seconds: float) -> dict:
    """One reader: count every ``measured_cp`` for ``seconds`` [s] (a process of its own, as a viewer would be)."""
    received = [0]

    def on_measured(sample) -> None:
        received[0] += 1

    session = zenoh.open(client_config(endpoint))
    subscriber = session.declare_subscriber(keys.arm_key("measured_cp"), on_measured)
    time.sleep(seconds)
    subscriber.undeclare()
    session.close()
    return {"received": received[0]}


def listen_to_everything(endpoint: str, seconds: float) -> dict:
    """Subscribe to every key of the engine until stdin closes, ``seconds`` [s] at most; the samples by key."""
    received: dict[str, int] = {}
    lock = threading.Lock()

    def on_sample(sample) -> None:
        key = str(sample.key_expr)
        with lock:
            received[key] = received.get(key, 0) + 1

    session = zenoh.open(client_config(endpoint))
    subscriber = session.declare_subscriber(f"{keys.ROOT}/**", on_sample)
    print("ready", flush=True)
    done = threading.Thread(target=sys.stdin.read, daemon=True)  # the bench closes our stdin when it is done
    done.start()
    done.join(seconds)
    subscriber.undeclare()
    session.close()
    with lock:
        return {"received": dict(sorted(received.items()))}


def main() -> None:
    parser = argparse.ArgumentParser(description="the API bench's clients")
    parser.add_argument("--endpoint", required=True)
    parser.add_argument("--seconds", type=float, required=True)
    parser.add_argument("--reader", action="store_true", help="be one of the measured_cp readers")
    parser.add_argument("--listen", action="store_true", help="listen to every key (bench --teleop's scene)")
    args = parser.parse_args()
    figures = read_measured_cp if args.reader else listen_to_everything if args.listen else run_clients
    print(json.dumps(figures(args.endpoint, args.seconds)), flush=True)


if __name__ == "__main__":
    main()
