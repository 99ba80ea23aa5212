"""The server client's own logic: the error shape, 503 retries. The HTTP
exchanges here use httpx's MockTransport to produce the server's error replies; the
client against the real server is covered by the end-to-end tests."""

from __future__ import annotations

import httpx
import numpy as np
import pytest

from compassnav.serve.client import ServerClient, ServerError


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
