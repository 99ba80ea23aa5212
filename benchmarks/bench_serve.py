"""The navigation server under load: step latency, throughput, saturation and memory.

Everything talks to 127.0.0.1 only, and every phase is bounded in steps and seconds.

1. **overhead** (in-process, pinned to one core): the server's own work of one step at
   the default camera (1920x1080) with the ``forward`` policy — decode the JPEG and the
   16-bit depth PNG, perceive (explored map + APM), overlay, prompt, choose — timed part
   by part, with and without the returned annotated image, then the whole request through
   the real app (FastAPI TestClient: multipart parsing and the JSON reply included), and a
   cProfile of the core path. Target: p50 < 50 ms.
2. **local**: a real ``compassnav serve --policy forward --stop never`` process (uvicorn),
   1, 4 and 16 concurrent clients (threads, one httpx connection and one session each)
   sending 1920x1080 frames: p50 / p99 step latency and steps/s.
3. **model**: the same with ``--policy openai:http://127.0.0.1:PORT/v1``, where PORT is a
   real OpenAI-compatible HTTP server in this process (stdlib ``http.server``) that
   answers ``<answer>1</answer>`` after a fixed delay (default 200 ms).
4. **soak**: clients create a session, step a few times and delete it, continuously, for
   ``--soak-seconds``; the server's RSS (``/proc/PID/status`` VmRSS) is sampled every
   second and its start, end and slope are printed (memory must stay flat).

A 503 (saturated, or too many sessions) is the server's documented back-pressure: the
client waits its ``Retry-After`` and sends the step again; 503s are counted apart. Any
other non-200 status, and a lost session (404 on a session the client holds), is an
error and makes the script exit 1.

    PYTHONPATH=src .venv/bin/python benchmarks/bench_serve.py [--clients 1,4,16]
        [--seconds 8] [--delay-ms 200] [--soak-seconds 20] [--phases overhead,local,model,soak]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import httpx
import numpy as np

from compassnav.serve.config import ServeConfig
from compassnav.serve.images import decode_depth, decode_rgb, encode_depth, encode_rgb
from compassnav.sim import make_simulator
from compassnav.sim.episodes import split_episode
from compassnav.sim.types import Pose

HOST = "127.0.0.1"
TOKEN = "bench-token"
HEADERS = {"Authorization": f"Bearer {TOKEN}"}
OVERHEAD_TARGET_MS = 50.0
FRAMES = 4  # distinct frames the clients cycle through (yaw steps of 30 deg at the episode start)
SOAK_STEPS_PER_SESSION = 5
RSS_FLAT_MIB = 30.0  # "flat": end - start of the soak's second half (one session's explored map is ~25 MB)
MAX_RETRIES_503 = 1000


def load() -> str:
    return "load {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


# -- frames -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray
    depth: np.ndarray
    pose: Pose
    rgb_jpeg: bytes
    depth_png: bytes


def render_frames(cfg: ServeConfig, n: int) -> list[Frame]:
    """``n`` frames of the first val episode at the server's default camera (real renderer)."""
    sim = make_simulator(cfg.sim)
    try:
        ep = split_episode(sim, "val", 0, "objectnav", 0, cfg.sim.episodes)
        sim.reset_to(ep.scene_id, ep.start)
        frames = []
        for i in range(n):
            pose = Pose(ep.start.x, ep.start.y, ep.start.yaw + i * np.pi / 6)
            obs = sim.render_at(pose)
            frames.append(Frame(obs.rgb, obs.depth, pose, encode_rgb(obs.rgb, "JPEG"), encode_depth(obs.depth)))
        return frames
    finally:
        sim.close()


def step_files(frame: Frame, return_image: bool = False) -> dict:
    return {"rgb": ("rgb.jpg", frame.rgb_jpeg, "image/jpeg"), "depth": ("depth.png", frame.depth_png, "image/png"),
            "meta": (None, json.dumps({"pose": list(frame.pose.to_list()), "return_image": return_image}))}


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


# -- 1. in-process overhead ---------------------------------------------------------------
def phase_overhead(cfg: ServeConfig, frames: list[Frame], steps: int, profile_rows: int) -> dict:
    from compassnav.policy.history import History  # noqa: PLC0415
    from compassnav.policy.navigator import Navigator  # noqa: PLC0415
    from compassnav.serve.agents import Agents  # noqa: PLC0415
    from compassnav.serve.metrics import ServerMetrics  # noqa: PLC0415
    from compassnav.serve.session import NavSession  # noqa: PLC0415

    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(before)})
    try:
        cam = cfg.sim.camera
        size, max_px = (cam.width, cam.height), cfg.limits.max_image_pixels
        with tempfile.TemporaryDirectory() as tmp:
            agents = Agents(cfg, ServerMetrics(), Path(tmp))

            def new_session() -> NavSession:  # as the app's POST /v1/sessions builds one
                nav = Navigator(agents.policy("bench"), agents.stop(), cfg.rules, History(cfg.history), cam.camera(),
                                "objectnav", "chair", cfg.apm, None)
                return NavSession("bench", nav, cfg.sim.agent, cfg.explored_map, cfg.limits.explored_map_size_m)

            session = new_session()

            def one(i: int, return_image: bool) -> list[float]:
                f = frames[i % len(frames)]
                t0 = time.perf_counter()
                rgb = decode_rgb(f.rgb_jpeg, size, max_px)
                t1 = time.perf_counter()
                depth = decode_depth(f.depth_png, size, max_px)
                t2 = time.perf_counter()
                result = session.step(rgb, depth, f.pose)
                t3 = time.perf_counter()
                if return_image:
                    encode_rgb(result.decision.nav.image, "PNG")
                t4 = time.perf_counter()
                return [t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0]

            out: dict = {}
            for return_image in (False, True):
                one(0, return_image)  # warm-up
                n = steps if not return_image else max(10, steps // 3)
                xs = np.asarray([one(i, return_image) for i in range(n)]) * 1000.0
                out[return_image] = {"n": n, "p50": np.percentile(xs, 50, axis=0), "p99": np.percentile(xs, 99, axis=0)}
            prof = cProfile.Profile()
            prof.enable()
            for i in range(min(steps, 30)):
                one(i, False)
            prof.disable()
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(profile_rows)
            out["profile"] = buf.getvalue()
            session.close()
            agents.close()
        out["request"] = _inprocess_requests(cfg, frames, steps)
    finally:
        os.sched_setaffinity(0, before)
    out["load"] = load()
    return out


def _inprocess_requests(cfg: ServeConfig, frames: list[Frame], steps: int) -> dict:
    """The whole step request through the real app in this process (TestClient)."""
    from fastapi.testclient import TestClient  # noqa: PLC0415

    from compassnav.serve.app import create_app  # noqa: PLC0415

    with TestClient(create_app(cfg, TOKEN)) as c:
        sid = c.post("/v1/sessions", json={"goal": "chair"}, headers=HEADERS).json()["session_id"]
        lat = []
        for i in range(steps + 1):
            files = step_files(frames[i % len(frames)])
            t0 = time.perf_counter()
            r = c.post(f"/v1/sessions/{sid}/step", files=files, headers=HEADERS)
            dt = time.perf_counter() - t0
            if r.status_code != 200:
                raise RuntimeError(f"in-process step answered {r.status_code}: {r.text[:200]}")
            if i:
                lat.append(dt * 1000.0)
        c.delete(f"/v1/sessions/{sid}", headers=HEADERS)
    return {"n": len(lat), "p50": pct(lat, 50), "p99": pct(lat, 99)}


# -- a real OpenAI-compatible endpoint with a fixed delay ---------------------------------
class SlowModel:
    """A chat-completions endpoint on 127.0.0.1 that answers ``answer`` after ``delay_s``."""

    def __init__(self, delay_s: float, answer: str = "<answer>1</answer>") -> None:
        reply = json.dumps({"choices": [{"message": {"role": "assistant", "content": answer}}]}).encode()
        counter = {"n": 0}
        lock = threading.Lock()

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def do_POST(self) -> None:  # noqa: N802
                n = int(self.headers.get("content-length", "0"))
                self.rfile.read(n)
                time.sleep(delay_s)
                with lock:
                    counter["n"] += 1
                self.send_response(200)
                self.send_header("content-type", "application/json")
                self.send_header("content-length", str(len(reply)))
                self.end_headers()
                self.wfile.write(reply)

            def log_message(self, *args) -> None:
                pass

        self.counter = counter
        self.httpd = ThreadingHTTPServer((HOST, 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://{HOST}:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


# -- a real server process ----------------------------------------------------------------
class Server:
    def __init__(self, policy: str, sets: list[str]) -> None:
        self.port = free_port()
        self.url = f"http://{HOST}:{self.port}"
        cmd = [sys.executable, "-m", "compassnav.cli.main", "serve", "--policy", policy, "--stop", "never",
               "--host", HOST, "--port", str(self.port), "--token", TOKEN, "--log-level", "warning"]
        for s in sets:
            cmd += ["--set", s]
        self.log = tempfile.TemporaryFile()
        self.proc = subprocess.Popen(cmd, stdout=self.log, stderr=subprocess.STDOUT, env={**os.environ})
        deadline = time.monotonic() + 60.0
        while True:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited with {self.proc.returncode}: {self.output()}")
            try:
                if httpx.get(self.url + "/healthz", timeout=1.0).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            if time.monotonic() > deadline:
                self.close()
                raise RuntimeError("server did not answer /healthz within 60 s")
            time.sleep(0.1)

    def rss_mib(self) -> float:
        with open(f"/proc/{self.proc.pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
        raise RuntimeError("no VmRSS")

    def output(self) -> str:
        self.log.seek(0)
        return self.log.read().decode(errors="replace")[-2000:]

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


@dataclass
class Tally:
    latencies_ms: list[float] = field(default_factory=list)
    ok: int = 0
    retried_503: int = 0
    errors: list[str] = field(default_factory=list)
    sessions: int = 0
    lock: threading.Lock = field(default_factory=threading.Lock)

    def error(self, what: str) -> None:
        with self.lock:
            self.errors.append(what)


def _post_retrying(client: httpx.Client, url: str, tally: Tally, stop_at: float, **kw) -> httpx.Response | None:
    """POST, waiting Retry-After on 503; None when time ran out while retrying."""
    for _ in range(MAX_RETRIES_503):
        r = client.post(url, **kw)
        if r.status_code != 503:
            return r
        if "retry-after" not in r.headers:
            tally.error(f"503 without Retry-After: {r.text[:120]}")
            return r
        with tally.lock:
            tally.retried_503 += 1
        if time.monotonic() + float(r.headers["retry-after"]) > stop_at:
            return None
        time.sleep(float(r.headers["retry-after"]))
    return None


def client_loop(base: str, frames: list[Frame], tally: Tally, stop_at: float, max_steps: int,
                steps_per_session: int | None, seed: int) -> None:
    """One robot: a session (recreated after ``steps_per_session`` steps if given), steps
    until ``stop_at`` or ``max_steps``."""
    with httpx.Client(base_url=base, headers=HEADERS, timeout=120.0) as c:
        steps, i = 0, seed
        while steps < max_steps and time.monotonic() < stop_at:
            r = _post_retrying(c, "/v1/sessions", tally, stop_at, json={"goal": "chair"})
            if r is None:
                return
            if r.status_code != 201:
                tally.error(f"create {r.status_code}: {r.text[:120]}")
                return
            sid = r.json()["session_id"]
            with tally.lock:
                tally.sessions += 1
            done_here = 0
            while steps < max_steps and time.monotonic() < stop_at and (
                    steps_per_session is None or done_here < steps_per_session):
                t0 = time.perf_counter()
                r = _post_retrying(c, f"/v1/sessions/{sid}/step", tally, stop_at, files=step_files(frames[i % len(frames)]))
                dt = time.perf_counter() - t0
                if r is None:  # out of time while waiting to retry a 503
                    steps = max_steps
                    break
                if r.status_code != 200:
                    tally.error(f"step {r.status_code}: {r.text[:120]}")
                    return
                with tally.lock:
                    tally.ok += 1
                    tally.latencies_ms.append(dt * 1000.0)
                steps, done_here, i = steps + 1, done_here + 1, i + 1
            r = c.delete(f"/v1/sessions/{sid}")
            if r.status_code != 204:
                tally.error(f"delete {r.status_code}: {r.text[:120]}")
                return


def run_clients(base: str, frames: list[Frame], n: int, seconds: float, max_steps: int,
                steps_per_session: int | None = None) -> tuple[Tally, float]:
    tally = Tally()
    stop_at = time.monotonic() + seconds
    threads = [threading.Thread(target=client_loop, args=(base, frames, tally, stop_at, max_steps, steps_per_session, k))
               for k in range(n)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return tally, time.perf_counter() - t0


def phase_load(policy: str, sets: list[str], frames: list[Frame], clients: list[int], seconds: float,
               max_steps: int) -> list[dict]:
    rows = []
    server = Server(policy, sets)
    try:
        run_clients(server.url, frames, 1, 2.0, 3)  # warm-up (imports, first allocations)
        for n in clients:
            tally, wall = run_clients(server.url, frames, n, seconds, max_steps)
            health = httpx.get(server.url + "/healthz").json()
            if health["sessions"]:
                tally.error(f"{health['sessions']} sessions left open after the clients deleted theirs")
            rows.append({"clients": n, "steps": tally.ok, "p50": pct(tally.latencies_ms, 50),
                         "p99": pct(tally.latencies_ms, 99), "steps_s": tally.ok / wall, "retried_503": tally.retried_503,
                         "errors": tally.errors, "sessions": tally.sessions, "load": load()})
    finally:
        server.close()
    return rows


def phase_soak(sets: list[str], frames: list[Frame], seconds: float, clients: int, steps_per_session: int) -> dict:
    server = Server("forward", sets)
    samples: list[tuple[float, float]] = []
    try:
        t0 = time.monotonic()
        result: dict = {}

        def load_thread() -> None:
            result["tally"], result["wall"] = run_clients(server.url, frames, clients, seconds, 10**9,
                                                          steps_per_session or None)

        th = threading.Thread(target=load_thread)
        th.start()
        while th.is_alive():
            samples.append((time.monotonic() - t0, server.rss_mib()))
            th.join(1.0)
        samples.append((time.monotonic() - t0, server.rss_mib()))
        health = httpx.get(server.url + "/healthz").json()
    finally:
        server.close()
    tally: Tally = result["tally"]
    t = np.asarray([s[0] for s in samples])
    m = np.asarray([s[1] for s in samples])
    half = t >= t[-1] / 2
    slope_all = float(np.polyfit(t, m, 1)[0]) * 60.0 if len(t) > 2 else float("nan")
    slope_half = float(np.polyfit(t[half], m[half], 1)[0]) * 60.0 if half.sum() > 2 else float("nan")
    if health["sessions"]:
        tally.error(f"{health['sessions']} sessions left open")
    return {"seconds": result["wall"], "clients": clients, "sessions": tally.sessions, "steps": tally.ok,
            "retried_503": tally.retried_503, "errors": tally.errors, "rss_first": float(m[0]),
            "rss_half": float(m[half][0]), "rss_end": float(m[-1]), "rss_max": float(m.max()),
            "slope_all": slope_all, "slope_half": slope_half, "samples": len(m), "load": load(),
            "series": [(float(t[j]), float(m[j])) for j in np.linspace(0, len(m) - 1, 11).round().astype(int)]}


# -- report -------------------------------------------------------------------------------
def print_load_rows(title: str, rows: list[dict]) -> None:
    print(f"\n{title}")
    print("| clients | steps | p50 ms | p99 ms | steps/s | 503 retried | sessions | errors | load |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['clients']} | {r['steps']} | {r['p50']:.1f} | {r['p99']:.1f} | {r['steps_s']:.1f} | "
              f"{r['retried_503']} | {r['sessions']} | {len(r['errors'])} | {r['load']} |")
        for e in r["errors"][:5]:
            print(f"    error: {e}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--phases", default="overhead,local,model,soak")
    ap.add_argument("--clients", default="1,4,16")
    ap.add_argument("--seconds", type=float, default=8.0, help="per load measurement")
    ap.add_argument("--max-steps", type=int, default=400, help="per client and measurement")
    ap.add_argument("--overhead-steps", type=int, default=40)
    ap.add_argument("--delay-ms", type=float, default=200.0, help="the model endpoint's answer delay")
    ap.add_argument("--soak-seconds", type=float, default=20.0)
    ap.add_argument("--soak-clients", type=int, default=4)
    ap.add_argument("--soak-steps", type=int, default=SOAK_STEPS_PER_SESSION,
                    help="steps per session before it is deleted and a new one created (0: one session per client)")
    ap.add_argument("--profile-rows", type=int, default=18)
    ap.add_argument("--set", dest="sets", action="append", default=[], help="server config override (repeatable), "
                    "e.g. limits.max_concurrent_steps=16")
    args = ap.parse_args()
    phases = set(args.phases.split(","))
    clients = [int(x) for x in args.clients.split(",")]
    cfg = ServeConfig()
    cam = cfg.sim.camera
    t0 = time.perf_counter()
    frames = render_frames(cfg, FRAMES)
    print(f"{FRAMES} frames {cam.width}x{cam.height}: JPEG {np.mean([len(f.rgb_jpeg) for f in frames]) / 1e3:.0f} kB, "
          f"depth PNG {np.mean([len(f.depth_png) for f in frames]) / 1e3:.0f} kB (rendered in "
          f"{time.perf_counter() - t0:.1f} s); {os.cpu_count()} CPUs; {load()}; server --set {args.sets or '-'}")
    failed = False

    if "overhead" in phases:
        o = phase_overhead(cfg, frames, args.overhead_steps, args.profile_rows)
        print(f"\nServer's own work per step, in-process, one core, {cam.width}x{cam.height}, policy forward "
              f"({o['load']})")
        print("| path | n | decode rgb | decode depth | perceive + decide | encode image | total p50 | total p99 |")
        print("|---|---|---|---|---|---|---|---|")
        for ri in (False, True):
            s = o[ri]
            print(f"| core, return_image={ri} | {s['n']} | " + " | ".join(f"{x:.1f}" for x in s["p50"][:4])
                  + f" | **{s['p50'][4]:.1f}** | {s['p99'][4]:.1f} |")
        r = o["request"]
        print(f"| whole request (TestClient: multipart, JSON) | {r['n']} | | | | | **{r['p50']:.1f}** | {r['p99']:.1f} |")
        verdict = "met" if o[False]["p50"][4] < OVERHEAD_TARGET_MS else "MISSED"
        print(f"target p50 < {OVERHEAD_TARGET_MS:.0f} ms (core path, no image back): {verdict}")
        print("\ncProfile of the core path (tottime):")
        print("\n".join(line for line in o["profile"].splitlines() if line.strip())[:4000])

    if "local" in phases:
        rows = phase_load("forward", args.sets, frames, clients, args.seconds, args.max_steps)
        print_load_rows(f"Real server (uvicorn), --policy forward --stop never, {cam.width}x{cam.height} JPEG + depth "
                        f"PNG, {args.seconds:.0f} s per row", rows)
        failed |= any(r["errors"] for r in rows)

    if "model" in phases:
        model = SlowModel(args.delay_ms / 1000.0)
        try:
            rows = phase_load(f"openai:{model.url}", [*args.sets, "openai.masking=none", "openai.retries=0"], frames,
                              clients, args.seconds, args.max_steps)
        finally:
            model.close()
        print_load_rows(f"Real server, --policy openai:<stdlib endpoint answering after {args.delay_ms:.0f} ms>, "
                        f"{cam.width}x{cam.height}, {args.seconds:.0f} s per row ({model.counter['n']} model calls)",
                        rows)
        failed |= any(r["errors"] for r in rows)

    if "soak" in phases:
        s = phase_soak(args.sets, frames, args.soak_seconds, args.soak_clients, args.soak_steps)
        print(f"\nSoak: {s['clients']} clients, each: create a session, {args.soak_steps or 'endless'} steps, delete; "
              f"{s['seconds']:.0f} s ({s['load']})")
        print("| sessions | steps | 503 retried | errors | RSS first | RSS at half | RSS end | RSS max | slope all "
              "| slope 2nd half |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        print(f"| {s['sessions']} | {s['steps']} | {s['retried_503']} | {len(s['errors'])} | {s['rss_first']:.0f} MiB | "
              f"{s['rss_half']:.0f} MiB | {s['rss_end']:.0f} MiB | {s['rss_max']:.0f} MiB | "
              f"{s['slope_all']:+.1f} MiB/min | {s['slope_half']:+.1f} MiB/min |")
        print("RSS over time: " + ", ".join(f"{ts:.0f} s {mib:.0f}" for ts, mib in s["series"]) + " (MiB)")
        for e in s["errors"][:5]:
            print(f"    error: {e}")
        flat = s["rss_end"] - s["rss_half"] < RSS_FLAT_MIB
        print(f"memory flat (end - half < {RSS_FLAT_MIB:.0f} MiB): {'yes' if flat else 'NO'}")
        failed |= bool(s["errors"]) or not flat
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
