"""The navigation server against hostile and careless clients.

The real app (``create_app``) in-process through FastAPI's TestClient, and where sockets,
threads or the process matter a real uvicorn server (in a thread, or ``compassnav serve``
as a subprocess). Frames come from the embedded simulator at 240x135. The slow model is a
real OpenAI-compatible HTTP endpoint (stdlib ``http.server``) that holds each answer until
the test releases it, so the concurrency tests are deterministic, not timed.

Every error must be JSON ``{"error": {"code", "message"}}`` without a traceback.
"""

from __future__ import annotations

import base64
import hmac
import json
import os
import socket
import struct
import subprocess
import sys
import threading
import time
import zlib
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest
import uvicorn
from fastapi.testclient import TestClient

from compassnav.serve.app import create_app
from compassnav.serve.config import TOKEN_ENV, ServeConfig
from compassnav.serve.images import encode_depth, encode_rgb
from compassnav.sim import make_simulator
from compassnav.sim.episodes import split_episode
from compassnav.sim.types import Pose

SRC = Path(__file__).resolve().parents[1] / "src"
TOKEN = "hostile-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
BASE = {"sim": {"camera": {"res_factor": 8}}}  # 240x135: the default camera, 8x smaller
W, H = 240, 135


def config(policy: str = "forward", **limits) -> ServeConfig:
    data = {**BASE, "policy": policy, "limits": limits}
    if policy.startswith("openai:"):
        data["openai"] = {"masking": "none", "retries": 0, "timeout_s": 30.0}
    return ServeConfig.model_validate(data)


def err(r: httpx.Response, status: int, code: str | None = None) -> dict:
    """``r`` is the documented error: ``status``, JSON {"error": {"code", "message"}}, no traceback."""
    assert r.status_code == status, (r.status_code, r.text[:300])
    assert r.headers["content-type"].startswith("application/json"), r.headers["content-type"]
    assert "Traceback" not in r.text
    body = r.json()
    assert set(body) == {"error"} and set(body["error"]) == {"code", "message"}, body
    assert isinstance(body["error"]["message"], str) and body["error"]["message"]
    if code is not None:
        assert body["error"]["code"] == code, body
    return body["error"]


# -- frames -------------------------------------------------------------------------------
class Frames:
    def __init__(self) -> None:
        cfg = ServeConfig.model_validate(BASE)
        sim = make_simulator(cfg.sim)
        try:
            ep = split_episode(sim, "val", 0, "objectnav", 0, cfg.sim.episodes)
            sim.reset_to(ep.scene_id, ep.start)
            self.obs = [sim.render_at(Pose(ep.start.x, ep.start.y, ep.start.yaw + k * np.pi / 3)) for k in range(4)]
        finally:
            sim.close()
        assert self.obs[0].rgb.shape == (H, W, 3)
        self.jpeg = [encode_rgb(o.rgb, "JPEG") for o in self.obs]
        self.png = [encode_rgb(o.rgb, "PNG") for o in self.obs]
        self.depth = [encode_depth(o.depth) for o in self.obs]

    def files(self, k: int = 0, rgb: bytes | None = None, depth: bytes | None = None, meta: str | None = None) -> dict:
        meta = meta if meta is not None else json.dumps({"pose": self.obs[k].pose.to_list()})
        return {"rgb": ("rgb.jpg", self.jpeg[k] if rgb is None else rgb, "image/jpeg"),
                "depth": ("depth.png", self.depth[k] if depth is None else depth, "image/png"),
                "meta": (None, meta)}


@pytest.fixture(scope="module")
def frames() -> Frames:
    return Frames()


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app(config(), TOKEN), raise_server_exceptions=False) as c:
        yield c


def new_session(c, **body) -> str:
    r = c.post("/v1/sessions", json={"goal": "chair", **body}, headers=AUTH)
    assert r.status_code == 201, r.text
    return r.json()["session_id"]


# -- hand-made image files ----------------------------------------------------------------
def png_header_only(width: int, height: int, bit_depth: int, color_type: int) -> bytes:
    """A PNG whose IHDR claims ``width`` x ``height`` with one tiny IDAT: a decompression
    bomb's header (a real bomb's IDAT would be megabytes of zeros inflating to gigabytes)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64)) + chunk(b"IEND", b"")


def jpeg_claiming(jpeg: bytes, width: int, height: int) -> bytes:
    """``jpeg`` with its frame header (SOF0) rewritten to claim ``width`` x ``height``."""
    i = jpeg.index(b"\xff\xc0")
    return jpeg[:i + 5] + struct.pack(">HH", height, width) + jpeg[i + 9:]


# == content types and multipart ===========================================================
def test_step_refuses_bodies_that_are_not_multipart(client, frames):
    sid = new_session(client)
    url = f"/v1/sessions/{sid}/step"
    err(client.post(url, json={"pose": [0, 0, 0]}, headers=AUTH), 415, "unsupported_media_type")
    err(client.post(url, content=b"hello", headers={**AUTH, "content-type": "text/plain"}), 415)
    err(client.post(url, content=frames.jpeg[0], headers={**AUTH, "content-type": "image/jpeg"}), 415)
    err(client.post(url, content=b"", headers=AUTH), 415)
    # multipart in name only: no boundary, a wrong boundary, garbage
    err(client.post(url, content=b"--x\r\n", headers={**AUTH, "content-type": "multipart/form-data"}), 400)
    body = b"--abc\r\ncontent-disposition: form-data; name=\"rgb\"\r\n\r\nxx\r\n--abc--\r\n"
    r = client.post(url, content=body, headers={**AUTH, "content-type": "multipart/form-data; boundary=zzz"})
    err(r, 400, "bad_multipart")
    # the session still works afterwards
    assert client.post(url, files=frames.files(), headers=AUTH).status_code == 200


def test_session_creation_refuses_what_is_not_a_session_request(client):
    for body in (b"not json", b"[1, 2, 3]", b"", b'{"goal": "chair",}', b"\xff\xfe"):
        err(client.post("/v1/sessions", content=body, headers={**AUTH, "content-type": "application/json"}), 422,
            "invalid_request")
    for req in ({"goal": "chair", "foo": 1},  # unknown field
                {"goal": "chair", "camera": {"fov": 90}},  # unknown camera field
                {"goal": "chair", "camera": {"width": "240"}},  # a string for a number
                {"goal": "chair", "camera": {"pitch": 0.9}},  # the floor out of view
                {"goal": "chair", "camera": {"width": 4096, "height": 4096}},  # more pixels than a step may have
                {"task": "pointnav", "goal": "chair"},
                {"goal": ""}, {"goal": "x" * 201}, {"instruction": "find the"}, {"instruction": "find the."}, {},
                {"task": "iin", "goal": "chair"},  # no goal image
                {"task": "iin", "goal": "chair", "goal_image": "%%%not base64"},
                {"goal": "chair", "goal_image": base64.b64encode(b"x").decode()},  # objectnav with a goal image
                {"goal": "chair", "oracle_episode": {"split": "val", "index": 0}}):  # no simulator beside it
        err(client.post("/v1/sessions", json=req, headers=AUTH), 422, "invalid_request")
    bomb = base64.b64encode(png_header_only(100_000, 100_000, 8, 2)).decode()
    err(client.post("/v1/sessions", json={"task": "iin", "goal": "chair", "goal_image": bomb}, headers=AUTH), 422,
        "bad_image")


def test_too_many_parts_and_oversized_parts(client, frames):
    sid = new_session(client)
    url = f"/v1/sessions/{sid}/step"
    extra_file = {**frames.files(), "extra": ("x.bin", b"1", "application/octet-stream")}
    err(client.post(url, files=extra_file, headers=AUTH), 422, "invalid_request")  # an unknown part
    twice = [*frames.files().items(), ("rgb", ("r2.jpg", frames.jpeg[1], "image/jpeg"))]
    err(client.post(url, files=twice, headers=AUTH), 422, "invalid_request")  # which rgb is the frame?
    four_files = [*frames.files().items(), *((f"x{i}", ("x", b"1", "a/b")) for i in range(2))]
    err(client.post(url, files=four_files, headers=AUTH), 400, "bad_multipart")
    err(client.post(url, files=frames.files(), data={"a": "1"}, headers=AUTH), 400, "bad_multipart")
    many = [("rgb", ("r", frames.jpeg[0], "image/jpeg"))] * 50
    err(client.post(url, files=many, headers=AUTH), 400, "bad_multipart")
    big_field = {"rgb": ("r", frames.jpeg[0]), "depth": ("d", frames.depth[0])}
    err(client.post(url, files=big_field, data={"meta": "x" * 70_000}, headers=AUTH), 400, "bad_multipart")
    big_file = {**frames.files(), "meta": ("meta.json", b" " * 70_000 + b"{}", "application/json")}
    err(client.post(url, files=big_file, headers=AUTH), 413, "too_large")
    as_fields = {"meta": json.dumps({"pose": [0, 0, 0]})}
    r = client.post(url, data={**as_fields}, files={"depth": ("d", frames.depth[0])}, headers=AUTH)
    err(r, 422, "invalid_request")  # rgb missing
    meta_as_file = {**frames.files(), "meta": ("m.json", json.dumps({"pose": [0.0, 0.0, 0.0]}).encode(), "x/y")}
    assert client.post(url, files=meta_as_file, headers=AUTH).status_code == 200


# == images ================================================================================
def test_truncated_and_garbage_images(client, frames):
    sid = new_session(client)
    url = f"/v1/sessions/{sid}/step"
    cases = {
        "rgb": [frames.jpeg[0][: len(frames.jpeg[0]) // 2], frames.jpeg[0][:-600], frames.png[0][: len(frames.png[0]) // 2],
                frames.jpeg[0][:20], b"", b"GIF89a" + b"\0" * 100, b"\xff\xd8\xff" + os.urandom(500)],
        "depth": [frames.depth[0][: len(frames.depth[0]) // 2], frames.depth[0][:-100], frames.depth[0][:40], b"",
                  os.urandom(300)],
    }
    for part, bad in cases.items():
        for data in bad:
            err(client.post(url, files=frames.files(**{part: data}), headers=AUTH), 422, "bad_image")
    assert client.post(url, files=frames.files(), headers=AUTH).json()["step"] == 0  # nothing above was a step


@pytest.mark.parametrize("part,bomb", [
    ("rgb", lambda f: png_header_only(100_000, 100_000, 8, 2)),
    ("rgb", lambda f: jpeg_claiming(f.jpeg[0], 60_000, 60_000)),
    ("rgb", lambda f: png_header_only(5000, 5000, 8, 2)),  # under PIL's own limit, over the server's
    ("depth", lambda f: png_header_only(100_000, 100_000, 16, 0)),
    ("depth", lambda f: png_header_only(4000, 4000, 16, 0)),
])
def test_decompression_bombs_are_refused_from_the_header(client, frames, part, bomb):
    sid = new_session(client)
    data = bomb(frames)
    assert len(data) < 200_000
    t0 = time.perf_counter()
    e = err(client.post(f"/v1/sessions/{sid}/step", files=frames.files(**{part: data}), headers=AUTH), 422, "bad_image")
    assert time.perf_counter() - t0 < 2.0  # no pixel was inflated
    assert part in e["message"]


def png_with_inflating_tail(pixels: np.ndarray, tail_bytes: int) -> bytes:
    """A valid 16-bit grayscale PNG of ``pixels`` whose IDAT goes on, after the image's rows,
    with ``tail_bytes`` of compressed zeros (about 1000:1): libpng inflated all of it."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    h, w = pixels.shape
    rows = b"".join(b"\0" + pixels[y].astype(">u2").tobytes() for y in range(h))
    z = zlib.compressobj(9)
    stream = z.compress(rows) + z.flush(zlib.Z_FULL_FLUSH)
    block = 1 << 24
    unit = z.compress(b"\0" * block) + z.flush(zlib.Z_FULL_FLUSH)  # byte-aligned, history reset: repeatable
    stream += unit * (tail_bytes // block) + z.flush()
    ihdr = struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", stream) + chunk(b"IEND", b"")


def test_a_png_whose_idat_inflates_past_its_rows_costs_only_its_rows(client, frames):
    """A depth PNG of the camera's size with 4 GB of zeros compressed after its rows (4 MB on
    the wire) cost tens of seconds of CPU per request: only the header's rows are inflated."""
    from compassnav.serve.images import decode_depth

    mm = np.clip(np.nan_to_num(frames.obs[0].depth) * 1000, 0, 65535).astype(np.uint16)
    data = png_with_inflating_tail(mm, 4 << 30)
    assert len(data) < 8 << 20
    t0 = time.perf_counter()
    depth = decode_depth(data, (W, H), W * H)
    assert time.perf_counter() - t0 < 2.0
    assert np.array_equal(depth, mm.astype(np.float32) / np.float32(1000.0))
    sid = new_session(client)
    t0 = time.perf_counter()
    r = client.post(f"/v1/sessions/{sid}/step", files=frames.files(depth=data), headers=AUTH)
    assert r.status_code == 200, r.text
    assert time.perf_counter() - t0 < 5.0


def test_a_depth_png_in_metres_is_refused(client, frames):
    """A depth PNG of metres (values up to ~5) was accepted without a word: no floor, no arrows."""
    sid = new_session(client)
    metres = np.clip(np.nan_to_num(frames.obs[0].depth), 0, 65).round().astype(np.uint16)
    data = cv2.imencode(".png", metres)[1].tobytes()
    e = err(client.post(f"/v1/sessions/{sid}/step", files=frames.files(depth=data), headers=AUTH), 422, "bad_image")
    assert "is it in metres?" in e["message"]
    blank = cv2.imencode(".png", np.zeros_like(metres))[1].tobytes()  # no return at all: a valid frame
    assert client.post(f"/v1/sessions/{sid}/step", files=frames.files(depth=blank), headers=AUTH).status_code == 200


def test_depth_must_be_a_16_bit_single_channel_png_of_the_camera_size(client, frames):
    sid = new_session(client)
    url = f"/v1/sessions/{sid}/step"
    mm = np.clip(np.nan_to_num(frames.obs[0].depth) * 1000, 0, 65535).astype(np.uint16)
    eight_bit = cv2.imencode(".png", (mm // 256).astype(np.uint8))[1].tobytes()
    sixteen_rgb = cv2.imencode(".png", np.dstack([mm, mm, mm]))[1].tobytes()
    for bad in (eight_bit, sixteen_rgb, frames.png[0], frames.jpeg[0],
                encode_depth(frames.obs[0].depth[:, :-8]), encode_depth(frames.obs[0].depth[::2, ::2])):
        err(client.post(url, files=frames.files(depth=bad), headers=AUTH), 422, "bad_image")
    for bad in (encode_rgb(frames.obs[0].rgb[:-1], "JPEG"), encode_rgb(frames.obs[0].rgb[:, :200], "PNG"),
                encode_rgb(np.zeros((H, W, 3), np.uint8)[:, :, :1].repeat(3, 2).transpose(1, 0, 2), "PNG")):
        err(client.post(url, files=frames.files(rgb=bad), headers=AUTH), 422, "bad_image")
    e = err(client.post(url, files=frames.files(depth=eight_bit), headers=AUTH), 422)
    assert "16-bit" in e["message"]
    # legitimate variants: a PNG frame, a depth with no returns at all
    assert client.post(url, files=frames.files(rgb=frames.png[0]), headers=AUTH).status_code == 200
    empty = encode_depth(np.zeros((H, W), np.float32))
    assert client.post(url, files=frames.files(depth=empty), headers=AUTH).status_code == 200


# == meta ==================================================================================
@pytest.mark.parametrize("meta", [
    '{"pose": [NaN, 0, 0]}', '{"pose": [0, Infinity, 0]}', '{"pose": [0, 0, -Infinity]}', '{"pose": [1e999, 0, 0]}',
    '{"pose": [1, 2]}', '{"pose": [1, 2, 3, 4]}', '{"pose": "1,2,3"}', '{"pose": ["1", "2", "3"]}',
    '{"pose": [true, 0, 0]}', '{"pose": null}', '{"pose": {"x": 0}}', "{}", "[0, 0, 0]", "not json", "",
    '{"pose": [0, 0, 0], "extra": 1}', '{"pose": [0, 0, 0], "return_image": "yes"}',
    '{"pose": [20000, 0, 0]}', '{"pose": [0, -1e7, 0]}',  # beyond any odometry (MAX_POSE_M)
])
def test_bad_meta(client, frames, meta):
    sid = new_session(client)
    err(client.post(f"/v1/sessions/{sid}/step", files=frames.files(meta=meta), headers=AUTH), 422, "invalid_request")


def test_odd_but_valid_poses(client, frames):
    sid = new_session(client)
    url = f"/v1/sessions/{sid}/step"
    for pose in ([0, 0, 0], [5000, -5000, 1e9], [0.0, 0.0, -50.0]):  # integers, a jump far off the explored map
        r = client.post(url, files=frames.files(meta=json.dumps({"pose": pose})), headers=AUTH)
        assert r.status_code == 200, r.text


# == sessions and auth =====================================================================
def test_unknown_and_expired_sessions(frames):
    with TestClient(create_app(config(session_ttl_s=1.0), TOKEN), raise_server_exceptions=False) as c:
        for sid in ("nope", "x" * 500, "..%2F..%2Fetc%2Fpasswd", "%00"):
            err(c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH), 404)
            err(c.delete(f"/v1/sessions/{sid}", headers=AUTH), 404)
        sid = new_session(c)
        assert c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH).status_code == 200
        time.sleep(1.2)
        err(c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH), 404, "unknown_session")
        err(c.delete(f"/v1/sessions/{sid}", headers=AUTH), 404, "unknown_session")
        assert c.get("/healthz").json()["sessions"] == 0
        sid = new_session(c)
        assert c.delete(f"/v1/sessions/{sid}", headers=AUTH).status_code == 204
        err(c.delete(f"/v1/sessions/{sid}", headers=AUTH), 404, "unknown_session")
        err(c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH), 404, "unknown_session")


def test_token_is_required_and_compared_in_constant_time(client, monkeypatch):
    calls = []
    real = hmac.compare_digest

    def spy(a, b):
        calls.append((a, b))
        return real(a, b)

    monkeypatch.setattr(hmac, "compare_digest", spy)
    bad = [{}, {"Authorization": "Bearer"}, {"Authorization": f"Bearer {TOKEN[:-1]}"},
           {"Authorization": f"Bearer {TOKEN}x"}, {"Authorization": f"bearer {TOKEN}"}, {"Authorization": TOKEN},
           {"Authorization": f"Basic {TOKEN}"}, {"Authorization": "Bearer " + "A" * 10_000},
           {"Authorization": f"Bearer {TOKEN}".encode() + b"\xff"}]
    for headers in bad:
        for method, url in (("POST", "/v1/sessions"), ("GET", "/metrics"), ("DELETE", "/v1/sessions/x"),
                            ("POST", "/v1/sessions/x/step"), ("GET", "/nowhere")):
            r = client.request(method, url, json={"goal": "chair"}, headers=headers)
            err(r, 401, "unauthorized")
            assert r.headers["www-authenticate"] == "Bearer"
    assert len(calls) == len(bad) * 5
    assert all(b == f"Bearer {TOKEN}".encode() for _, b in calls)
    assert client.get("/healthz").status_code == 200  # the one open route
    assert client.get("/metrics", headers=AUTH).status_code == 200


def test_error_bodies_of_the_framework_are_json_too(client):
    err(client.get("/nowhere", headers=AUTH), 404)
    err(client.put("/v1/sessions", headers=AUTH), 405)
    err(client.get("/v1/sessions/x/step", headers=AUTH), 405)
    err(client.post("/healthz"), 405)


# == body size =============================================================================
def test_body_over_the_limit_with_and_without_content_length(frames):
    limit = 20_000
    with TestClient(create_app(config(max_body_bytes=limit), TOKEN), raise_server_exceptions=False) as c:
        sid = new_session(c)
        url = f"/v1/sessions/{sid}/step"
        big = b"x" * (limit + 1)
        multipart = {**AUTH, "content-type": "multipart/form-data; boundary=abc"}
        err(c.post(url, content=big, headers=multipart), 413, "too_large")
        err(c.post("/v1/sessions", content=big, headers=AUTH), 413, "too_large")

        def chunks():
            for _ in range(limit // 1000 + 5):
                yield b"y" * 1000

        r = c.post(url, content=chunks(), headers=multipart)
        assert "content-length" not in r.request.headers and r.request.headers["transfer-encoding"] == "chunked"
        err(r, 413, "too_large")
        err(c.post("/v1/sessions", content=chunks(), headers=AUTH), 413, "too_large")
        err(c.post(url, files=frames.files(rgb=frames.png[0] * 3), headers=AUTH), 413, "too_large")
        assert c.post(url, files=frames.files(), headers=AUTH).status_code == 200  # under the limit: fine


# == a real server: concurrency, saturation, timeouts =====================================
class _WideBacklogServer(ThreadingHTTPServer):
    """socketserver listens with a backlog of 5: the 44 connections of a saturation test
    arriving at once overflow it and wait out SYN retransmits (1 + 2 + 4 + 8 + 16 s), which
    on a loaded machine outlast the test's wait. A real model server listens wider."""

    request_queue_size = 128
    daemon_threads = True


class HeldModel:
    """A real OpenAI-compatible endpoint on 127.0.0.1: each request waits until
    :meth:`release` (or answers at once when ``held=False``), then ``answer``."""

    def __init__(self, answer: str = "<answer>1</answer>", held: bool = True) -> None:
        self.arrived = threading.Semaphore(0)
        self.gate = threading.Event()
        if not held:
            self.gate.set()
        self.calls = 0
        reply = json.dumps({"choices": [{"message": {"role": "assistant", "content": answer}}]}).encode()
        model = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def do_POST(self) -> None:  # noqa: N802
                self.rfile.read(int(self.headers.get("content-length", "0")))
                model.calls += 1
                model.arrived.release()
                model.gate.wait(30.0)
                self.send_response(200)
                self.send_header("content-type", "application/json")
                self.send_header("content-length", str(len(reply)))
                self.end_headers()
                self.wfile.write(reply)

            def log_message(self, *args) -> None:
                pass

        self.httpd = _WideBacklogServer(("127.0.0.1", 0), Handler)
        self.spec = f"openai:http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        threading.Thread(target=self.httpd.serve_forever, daemon=True).start()

    def wait_arrival(self, timeout: float = 20.0) -> None:
        assert self.arrived.acquire(timeout=timeout), "the server never called the model"

    def release(self) -> None:
        self.gate.set()

    def close(self) -> None:
        self.gate.set()
        self.httpd.shutdown()
        self.httpd.server_close()


class LiveServer:
    """The app under a real uvicorn server (sockets, its event loop) in a thread."""

    def __init__(self, cfg: ServeConfig) -> None:
        self.server = uvicorn.Server(uvicorn.Config(create_app(cfg, TOKEN), host="127.0.0.1", port=0,
                                                    log_level="warning", access_log=False))
        self.thread = threading.Thread(target=self.server.run, daemon=True)

    def __enter__(self) -> LiveServer:
        self.thread.start()
        deadline = time.monotonic() + 30.0
        while not self.server.started:
            assert self.thread.is_alive() and time.monotonic() < deadline, "uvicorn did not start"
            time.sleep(0.02)
        port = self.server.servers[0].sockets[0].getsockname()[1]
        self.url = f"http://127.0.0.1:{port}"
        return self

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, headers=AUTH, timeout=60.0)

    def __exit__(self, *exc) -> None:
        self.server.should_exit = True
        self.thread.join(15.0)


def in_thread(fn, *args) -> tuple[threading.Thread, dict]:
    out: dict = {}

    def run() -> None:
        out["r"] = fn(*args)

    t = threading.Thread(target=run)
    t.start()
    return t, out


def step(c: httpx.Client, sid: str, files: dict) -> httpx.Response:
    return c.post(f"/v1/sessions/{sid}/step", files=files)


@pytest.mark.slow
def test_sessions_stepping_at_once_share_no_state(frames):
    """Two sessions step at the same time on a real server; each sees only its own past:
    replies equal those of the same session stepping alone, and after the first chose the
    turn-around (whose cooldown removes action 0) the second's first step still offers 0."""
    model = HeldModel("<answer>0</answer>", held=False)
    seq_a = [0, 1, 2, 3, 1, 2]
    seq_b = [3, 2, 1, 0, 3, 2]
    try:
        with LiveServer(config(model.spec, max_concurrent_steps=4)) as srv, srv.client() as c:
            def run(seq, sid=None):
                sid = sid or new_session(c)
                return [step(c, sid, frames.files(k)).json() for k in seq]

            alone_a, alone_b = run(seq_a), run(seq_b)
            assert alone_a[0]["candidate_id"] == 0 and alone_a[0]["candidates"][0]["id"] == 0
            assert all(k["id"] != 0 for k in alone_a[1]["candidates"])  # the cooldown of action 0
            for _ in range(3):  # interleaved for real: both sessions' steps in flight together
                sa, sb = new_session(c), new_session(c)
                with srv.client() as c2:
                    ta, out_a = in_thread(run, seq_a, sa)
                    out_b = [step(c2, sb, frames.files(k)).json() for k in seq_b]
                    ta.join(60)
                assert out_a["r"] == alone_a
                assert out_b == alone_b
            late = new_session(c)  # after all that history: a fresh session, action 0 offered
            first = step(c, late, frames.files(0)).json()
            assert first == alone_a[0]
    finally:
        model.close()


def test_a_timed_out_step_makes_no_further_model_call(frames):
    """After its 504 an abandoned step went on: the Stop Agent's late first "1" brought the
    default arrows and a second policy call for a session already closed."""
    stop, policy = HeldModel("<answer>1</answer>"), HeldModel("<answer>1</answer>", held=False)
    cfg = ServeConfig.model_validate({**BASE, "policy": policy.spec, "stop": stop.spec,
                                      "openai": {"masking": "none", "retries": 0, "timeout_s": 30.0},
                                      "limits": {"step_timeout_s": 0.5}})
    try:
        with TestClient(create_app(cfg, TOKEN), raise_server_exceptions=False) as c:
            sid = new_session(c)
            t0 = time.monotonic()
            err(c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH), 504, "step_timeout")
            assert time.monotonic() - t0 < 5.0  # closing the session no longer waits for the held Stop Agent
            calls = policy.calls
            stop.release()  # the Stop Agent answers "1" now, after the 504
            stop.wait_arrival()
            time.sleep(1.0)
            assert policy.calls == calls, "the abandoned step called the policy again"
            assert c.get("/healthz").json()["steps_in_flight"] == 0
    finally:
        stop.close()
        policy.close()


@pytest.mark.slow
def test_concurrent_steps_of_one_session_are_refused_not_queued(frames):
    model = HeldModel()
    try:
        with LiveServer(config(model.spec)) as srv, srv.client() as c, srv.client() as c2:
            sid = new_session(c)
            t, out = in_thread(step, c, sid, frames.files(0))
            model.wait_arrival()
            err(step(c2, sid, frames.files(1)), 409, "session_busy")
            other = new_session(c2)  # another session is not blocked by it
            t2, out2 = in_thread(step, c2, other, frames.files(1))
            model.wait_arrival()
            model.release()
            t.join(30)
            t2.join(30)
            assert out["r"].status_code == 200 and out["r"].json()["step"] == 0
            assert out2["r"].status_code == 200
            assert step(c, sid, frames.files(1)).json()["step"] == 1  # the refused one was never a step
    finally:
        model.close()


@pytest.mark.slow
def test_saturation_answers_503_with_retry_after(frames):
    model = HeldModel()
    try:
        with LiveServer(config(model.spec, max_concurrent_steps=1, retry_after_s=2)) as srv, \
                srv.client() as c, srv.client() as c2:
            a, b = new_session(c), new_session(c2)
            t, out = in_thread(step, c, a, frames.files(0))
            model.wait_arrival()
            r = step(c2, b, frames.files(1))
            err(r, 503, "saturated")
            assert r.headers["retry-after"] == "2"
            assert c2.get("/healthz").json()["steps_in_flight"] == 1
            model.release()
            t.join(30)
            assert out["r"].status_code == 200
            assert step(c2, b, frames.files(1)).json()["step"] == 0  # the 503 was not a step
            metrics = c.get("/metrics").text
            assert 'compassnav_errors_total{code="503"} 1.0' in metrics
    finally:
        model.close()


@pytest.mark.slow
def test_a_step_waits_for_a_slot_up_to_queue_wait_s(frames):
    """The short queue: a step that finds every slot busy waits (``limits.queue_wait_s``)
    and is served when one frees, instead of a 503."""
    model = HeldModel()
    try:
        with LiveServer(config(model.spec, max_concurrent_steps=1, queue_wait_s=20.0)) as srv, \
                srv.client() as c, srv.client() as c2:
            a, b = new_session(c), new_session(c2)
            t, out = in_thread(step, c, a, frames.files(0))
            model.wait_arrival()
            t2, out2 = in_thread(step, c2, b, frames.files(1))
            time.sleep(0.5)
            assert model.calls == 1 and c.get("/healthz").json()["steps_in_flight"] == 1  # b waits for the slot
            model.release()
            t.join(30)
            t2.join(30)
            assert out["r"].status_code == 200 and out2["r"].status_code == 200 and model.calls == 2
    finally:
        model.close()


def test_max_sessions_answers_503(frames):
    with TestClient(create_app(config(max_sessions=2, retry_after_s=3), TOKEN), raise_server_exceptions=False) as c:
        a, _ = new_session(c), new_session(c)
        r = c.post("/v1/sessions", json={"goal": "chair"}, headers=AUTH)
        err(r, 503, "too_many_sessions")
        assert r.headers["retry-after"] == "3"
        assert c.delete(f"/v1/sessions/{a}", headers=AUTH).status_code == 204
        new_session(c)
        assert c.get("/healthz").json()["sessions"] == 2


@pytest.mark.slow
def test_step_timeout_answers_504_and_closes_the_session(frames):
    model = HeldModel()
    try:
        with LiveServer(config(model.spec, step_timeout_s=0.5, max_concurrent_steps=1)) as srv, srv.client() as c:
            sid = new_session(c)
            t0 = time.monotonic()
            err(step(c, sid, frames.files(0)), 504, "step_timeout")
            assert time.monotonic() - t0 < 10.0
            err(step(c, sid, frames.files(0)), 404, "unknown_session")
            health = c.get("/healthz").json()
            assert health["sessions"] == 0
            # the abandoned computation keeps its slot until it really ends ...
            other = new_session(c)
            err(step(c, other, frames.files(0)), 503, "saturated")
            model.release()  # ... and then gives it back
            deadline = time.monotonic() + 20.0
            while c.get("/healthz").json()["steps_in_flight"] and time.monotonic() < deadline:
                time.sleep(0.05)
            r = step(c, other, frames.files(0))
            assert r.status_code == 200, r.text
    finally:
        model.close()


def _raw(url: str, request: bytes) -> bytes:
    host, port = url.removeprefix("http://").split(":")
    with socket.create_connection((host, int(port)), timeout=20) as s:
        s.sendall(request)
        chunks = []
        while True:
            try:
                data = s.recv(65536)
            except ConnectionResetError:
                break
            if not data:
                break
            chunks.append(data)
    return b"".join(chunks)


@pytest.mark.slow
def test_real_process_refuses_big_chunked_bodies_and_bad_tokens(tmp_path):
    """``compassnav serve`` as a process: a chunked body over the limit is a JSON 413 over
    the wire (before the whole body is sent), a wrong token a 401."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "PYTHONPATH": str(SRC), TOKEN_ENV: TOKEN}
    cmd = [sys.executable, "-m", "compassnav.cli.main", "serve", "--port", str(port), "--log-level", "warning",
           "--set", "limits.max_body_bytes=4096", "--set", "sim.camera.res_factor=8"]
    log = tmp_path / "server.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60.0
        while True:
            assert proc.poll() is None, log.read_text()
            try:
                if httpx.get(url + "/healthz", timeout=1.0).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, "the server did not start"
            time.sleep(0.1)
        err(httpx.post(url + "/v1/sessions", json={"goal": "chair"}, headers={"Authorization": "Bearer no"}), 401)
        sid = httpx.post(url + "/v1/sessions", json={"goal": "chair"}, headers=AUTH).json()["session_id"]
        head = (f"POST /v1/sessions/{sid}/step HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\n"
                "Content-Type: multipart/form-data; boundary=abc\r\nTransfer-Encoding: chunked\r\n\r\n").encode()
        chunk = b"%x\r\n%s\r\n" % (2000, b"z" * 2000)
        reply = _raw(url, head + chunk * 4 + b"0\r\n\r\n")
        status, _, rest = reply.partition(b"\r\n")
        assert status.startswith(b"HTTP/1.1 413"), reply[:300]
        body = json.loads(rest.split(b"\r\n\r\n", 1)[1])
        assert body["error"]["code"] == "too_large"
        declared = (f"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {TOKEN}\r\n"
                    "Content-Type: application/json\r\nContent-Length: 999999999\r\n\r\n{}").encode()
        assert _raw(url, declared).startswith(b"HTTP/1.1 413")
        assert httpx.get(url + "/healthz").json()["status"] == "ok"  # still serving
    finally:
        proc.terminate()
        proc.wait(15)
    assert "Traceback" not in log.read_text()


@pytest.mark.parametrize("host,env_token", [("0.0.0.0", None), ("::", None), ("robot.example.com", None),
                                            ("0.0.0.0", "")])
def test_cli_refuses_a_public_bind_without_a_token(host, env_token):
    env = {k: v for k, v in os.environ.items() if k != TOKEN_ENV}
    env["PYTHONPATH"] = str(SRC)
    if env_token is not None:
        env[TOKEN_ENV] = env_token
    r = subprocess.run([sys.executable, "-m", "compassnav.cli.main", "serve", "--host", host, "--port", "0"],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "token" in lines[0] and host in lines[0], r.stderr
    assert "Traceback" not in r.stderr + r.stdout


def test_an_openai_override_keeps_the_servers_answer_cache_off():
    """Any ``openai.*`` override rebuilt the section from OpenAIConfig's defaults, whose
    cache is on: a robot standing still got its old answer from a disk cache that grew."""
    from compassnav.config import load_config

    assert ServeConfig().openai.cache is False
    cfg = load_config(ServeConfig, None, ["openai.masking=none", "openai.timeout_s=5"])
    assert cfg.openai.cache is False and cfg.openai.masking == "none"
    assert load_config(ServeConfig, None, ["openai.cache=true"]).openai.cache is True


def test_an_unreachable_model_endpoint_is_a_502_not_a_500(frames):
    """A policy endpoint that refuses connections: a JSON 502 with Retry-After from the first
    unanswered step (never the default move: a robot must not drive blind), never a 500."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        dead = s.getsockname()[1]  # closed again: connections are refused
    cfg = ServeConfig.model_validate({**BASE, "policy": f"openai:http://127.0.0.1:{dead}/v1",
                                      "openai": {"retries": 0, "max_failures_in_a_row": 2}})
    with TestClient(create_app(cfg, TOKEN), raise_server_exceptions=False) as c:
        sid = new_session(c)
        for _ in range(3):  # also past max_failures_in_a_row
            r = c.post(f"/v1/sessions/{sid}/step", files=frames.files(), headers=AUTH)
            err(r, 502, "model_unavailable")
            assert r.headers["retry-after"] == "1"
            assert str(dead) not in r.text  # the endpoint's address stays on the server


@pytest.mark.slow
def test_more_step_slots_than_anyio_threads_are_all_used(frames):
    """``max_concurrent_steps`` above anyio's default 40 worker threads: every admitted step
    runs at once (none waits for a thread, where a timeout would have leaked its slot)."""
    n = 44
    model = HeldModel()
    try:
        with LiveServer(config(model.spec, max_concurrent_steps=n, max_sessions=n)) as srv, srv.client() as c:
            sids = [new_session(c) for _ in range(n)]
            clients = [srv.client() for _ in range(n)]
            try:
                running = [in_thread(step, cl, sid, frames.files(k % 4)) for k, (cl, sid) in
                           enumerate(zip(clients, sids, strict=True))]
                for _ in range(n):
                    model.wait_arrival(timeout=30.0)  # all n steps call the model together
                assert c.get("/healthz").json()["steps_in_flight"] == n
                model.release()
                for t, _ in running:
                    t.join(60)
                assert [out["r"].status_code for _, out in running] == [200] * n
            finally:
                for cl in clients:
                    cl.close()
    finally:
        model.close()
