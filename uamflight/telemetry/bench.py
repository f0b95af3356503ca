"""`uamflight bench telemetry`: what the control path pays per `publish()`, and loopback latency.

1. Hand-off cost: `TelemetryPublisher.publish()` of a prebuilt ObserverMsg (the rate check and the
   bounded deque append; encoding and the put are the worker's), timed in a batch (mean) and per call (p99).
   Building the message with `model_construct` is reported separately.
2. Loopback latency at 100 Hz between two processes on 127.0.0.1 (multicast scouting off): a child process
   subscribes; the message's own `t_s` carries `time.perf_counter()` at publish (CLOCK_MONOTONIC, shared by
   processes on Linux), so the latency includes the hand-off, the worker wake-up, JSON encoding, Zenoh, and
   the subscriber's decode.
"""

from __future__ import annotations

import argparse
import json
import random
import subprocess
import sys
import time
from typing import Any

import numpy as np

from uamflight.config.app import TelemetryConfig, TelemetryRates
from uamflight.telemetry.messages import ObserverMsg

TARGET_PUBLISH_US = 20.0
TARGET_P99_MS = 5.0
_WARMUP = 20

_CHILD = r"""
import json, sys, threading, time, zenoh
from uamflight.telemetry.session import zenoh_config
port, n, timeout_s = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
lat, done = [], threading.Event()
def cb(sample):
    t = time.perf_counter()
    lat.append(t - json.loads(sample.payload.to_bytes())["t_s"])
    if len(lat) >= n:
        done.set()
s = zenoh.open(zenoh_config(listen=[f"tcp/127.0.0.1:{port}"]))
sub = s.declare_subscriber("uam/bench/observer", cb)
print("ready", flush=True)
done.wait(timeout_s)
print(json.dumps(lat[:n]), flush=True)
s.close()
"""


def _publish_cost(n: int) -> dict[str, float]:
    from uamflight.telemetry.zenoh import TelemetryPublisher

    cfg = TelemetryConfig(enabled=True, listen=(), queue_depth=1024)
    tp = TelemetryPublisher("benchlocal", cfg)
    tp.start()
    try:
        msgs = [
            ObserverMsg.model_construct(
                t_s=i * 0.01, tau_body_nm=(0.1, 0.0, 0.0), threshold_nm=0.4, armed=True
            )
            for i in range(2 * n)
        ]
        t0 = time.perf_counter()
        for m in msgs[:n]:
            tp.publish("observer", m)
        batch_s = time.perf_counter() - t0
        per_call = np.empty(n)
        pc = time.perf_counter
        for k, m in enumerate(msgs[n:]):
            a = pc()
            tp.publish("observer", m)
            per_call[k] = pc() - a
        t0 = time.perf_counter()
        for i in range(n):
            ObserverMsg.model_construct(
                t_s=i * 0.01, tau_body_nm=(0.1, 0.0, 0.0), threshold_nm=0.4, armed=True
            )
        build_s = time.perf_counter() - t0
    finally:
        tp.stop()
    return {
        "publish_us": round(batch_s / n * 1e6, 3),
        "publish_p99_us": round(float(np.percentile(per_call, 99)) * 1e6, 3),
        "publish_max_us": round(float(per_call.max()) * 1e6, 1),
        "build_msg_us": round(build_s / n * 1e6, 3),
        "published_by_worker": tp.stats.published["observer"],
        "dropped": tp.stats.dropped["observer"],
    }


def _loopback(n: int, rate_hz: float) -> dict[str, Any]:
    from uamflight.telemetry.zenoh import TelemetryPublisher

    port = random.randint(20000, 60000)
    child = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(port), str(n), str(n / rate_hz + 10.0)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("bench subscriber did not start")
        cfg = TelemetryConfig(
            enabled=True,
            listen=(),
            connect=(f"tcp/127.0.0.1:{port}",),
            rates_hz=TelemetryRates(observer=2000.0),
        )
        with TelemetryPublisher("bench", cfg) as tp:
            deadline = time.perf_counter() + 5.0
            while not tp.has_subscribers("observer") and time.perf_counter() < deadline:
                time.sleep(0.01)  # the subscription must have reached us, or the first messages go nowhere
            period = 1.0 / rate_hz
            t_next = time.perf_counter()
            for _ in range(n + _WARMUP):
                # After a stall, do not burst to catch up: keep >= one period between messages.
                t_next = max(t_next + period, time.perf_counter())
                while (now := time.perf_counter()) < t_next:
                    time.sleep(min(t_next - now, 0.002))
                tp.publish(
                    "observer",
                    ObserverMsg.model_construct(
                        t_s=time.perf_counter(), tau_body_nm=(0.0, 0.0, 0.0), threshold_nm=0.4, armed=False
                    ),
                )
            out, _ = child.communicate(timeout=15.0)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    lat_all = json.loads(out.strip().splitlines()[-1])
    lat = np.array(lat_all[_WARMUP:]) * 1e3
    if lat.size == 0:
        raise RuntimeError("no message reached the bench subscriber")
    return {
        "rate_hz": rate_hz,
        "received": len(lat_all),
        "sent": n + _WARMUP,
        "latency_p50_ms": round(float(np.percentile(lat, 50)), 3),
        "latency_p99_ms": round(float(np.percentile(lat, 99)), 3),
        "latency_max_ms": round(float(lat.max()), 3),
    }


def _host_jitter(n: int) -> float:
    """p99 overshoot of a 10 ms sleep [ms]: this host's own scheduling stalls, the floor under any p99."""
    over = np.empty(n)
    for k in range(n):
        a = time.perf_counter()
        time.sleep(0.01)
        over[k] = time.perf_counter() - a - 0.01
    return round(float(np.percentile(over, 99)) * 1e3, 3)


def run_bench(args: argparse.Namespace) -> int:
    quick = bool(getattr(args, "quick", False))
    res: dict[str, Any] = _publish_cost(20_000 if quick else 100_000)
    res.update(_loopback(150 if quick else 400, 100.0))
    res["host_sleep_overshoot_p99_ms"] = _host_jitter(50 if quick else 200)
    res["publish_target_us"] = TARGET_PUBLISH_US
    res["latency_p99_target_ms"] = TARGET_P99_MS
    res["ok"] = bool(res["publish_us"] <= TARGET_PUBLISH_US and res["latency_p99_ms"] <= TARGET_P99_MS)
    if getattr(args, "json", False):
        print(json.dumps(res))
    else:
        print(
            f"publish(): {res['publish_us']} us mean, p99 {res['publish_p99_us']} us "
            f"(target <= {TARGET_PUBLISH_US}); building the message {res['build_msg_us']} us"
        )
        print(
            f"loopback at 100 Hz: p50 {res['latency_p50_ms']} ms, p99 {res['latency_p99_ms']} ms "
            f"(target <= {TARGET_P99_MS}), max {res['latency_max_ms']} ms; "
            f"{res['received']}/{res['sent']} received"
        )
        print(f"host: a 10 ms sleep overshoots by {res['host_sleep_overshoot_p99_ms']} ms at p99")
    return 0 if res["ok"] else 1
