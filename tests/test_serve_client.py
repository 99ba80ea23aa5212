"""The server client's own logic: image codecs, the error shape, 503 retries. The HTTP
exchanges here use httpx's MockTransport to produce the server's error replies; the
client against the real server is covered by the end-to-end tests."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from compassnav.serve.client import (
    ServerClient,
    ServerError,
    decode_depth_png,
    decode_rgb,
    encode_depth_png,
    encode_rgb,
)


def test_depth_survives_the_png_in_millimetres_and_bad_values_read_as_no_return() -> None:
    depth = np.array([[0.0, 1.2344, 65.535], [70.0, np.nan, -1.0]], dtype=np.float32)
    back = decode_depth_png(encode_depth_png(depth))
    np.testing.assert_allclose(back, [[0.0, 1.234, 65.535], [0.0, 0.0, 0.0]], atol=1e-6)
    assert back.dtype == np.float32


def test_rgb_survives_png_exactly_and_jpeg_closely() -> None:
    rgb = np.zeros((16, 24, 3), np.uint8)
    rgb[:, :12] = (200, 30, 10)
    np.testing.assert_array_equal(decode_rgb(encode_rgb(rgb, "png")), rgb)
    assert np.abs(decode_rgb(encode_rgb(rgb, "jpeg")).astype(int) - rgb).mean() < 4.0
    with pytest.raises(ValueError, match="HxWx3 uint8"):
        encode_rgb(rgb[:, :, 0])


def _client(handler, **kwargs) -> ServerClient:
    return ServerClient("http://server", transport=httpx.MockTransport(handler), **kwargs)


def test_a_json_error_becomes_a_server_error_with_the_servers_message() -> None:
    def handler(request: httpx.Request) -> httpx.Response:
        assert request.headers["Authorization"] == "Bearer s3cret"
        return httpx.Response(404, json={"error": {"code": "session_not_found", "message": "no session abc"}})

    with _client(handler, token="s3cret") as client, pytest.raises(ServerError, match="no session abc") as err:
        client.step("abc", np.zeros((16, 16, 3), np.uint8), np.zeros((16, 16), np.float32), (0.0, 0.0, 0.0))
    assert err.value.status == 404 and err.value.code == "session_not_found"


def test_a_saturated_server_is_retried_honouring_retry_after() -> None:
    replies = [httpx.Response(503, headers={"Retry-After": "2"}, json={"error": {"code": "busy", "message": "x"}}),
               httpx.Response(200, json={"status": "ok"})]
    slept: list[float] = []
    with _client(lambda request: replies.pop(0), sleep=slept.append) as client:
        assert client.health() == {"status": "ok"}
    assert slept == [2.0]


def test_retries_run_out_into_an_error_and_an_unreachable_server_is_an_error() -> None:
    def busy(request: httpx.Request) -> httpx.Response:
        return httpx.Response(503, json={"error": {"code": "saturated", "message": "all slots busy"}})

    with _client(busy, retries=2, sleep=lambda s: None) as client, pytest.raises(ServerError, match="all slots busy"):
        client.health()

    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("connection refused")

    with _client(refuse) as client, pytest.raises(ServerError, match="ConnectError") as err:
        client.health()
    assert err.value.status is None
