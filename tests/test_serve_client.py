"""The server client's own logic: the error shape, 503 retries. The HTTP
exchanges here use httpx's MockTransport to produce the server's error replies; the
client against the real server is covered by the end-to-end tests."""

from __future__ import annotations

import inspect

import httpx
import numpy as np
import pytest

from compassnav.serve.client import ServerClient, ServerError
from compassnav.serve.relay_config import ServerConfig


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


def test_settings_are_the_server_configs_not_literals_in_signatures() -> None:
    """Timeout, retries, backoff and frame format have one home, ServerConfig: the client's
    signatures repeat no value, and ``from_config`` takes them all (the relay's way)."""
    for fn in (ServerClient.__init__, ServerClient.step, ServerClient.from_config):
        literals = {name: p.default for name, p in inspect.signature(fn).parameters.items()
                    if isinstance(p.default, (int, float, str)) and not isinstance(p.default, bool)}
        assert literals == {}, fn.__qualname__
    default = ServerConfig()
    with _client(lambda request: httpx.Response(200, json={})) as client:
        assert (client.retries, client.backoff_s) == (default.retries, default.backoff_s)
        assert client._http.timeout.read == default.timeout_s
        assert client.config.rgb_format == default.rgb_format == "jpeg"

    names: list[str] = []

    def step(request: httpx.Request) -> httpx.Response:
        names.append(request.content.split(b'name="rgb"; filename="', 1)[1].split(b'"', 1)[0].decode())
        return httpx.Response(503, json={"error": {"code": "saturated", "message": "busy"}})

    cfg = ServerConfig(url="http://server", retries=1, backoff_s=0.25, timeout_s=5.0, rgb_format="png")
    slept: list[float] = []
    with ServerClient.from_config(cfg, sleep=slept.append, transport=httpx.MockTransport(step)) as client, \
            pytest.raises(ServerError, match="busy"):
        client.step("abc", np.zeros((16, 16, 3), np.uint8), np.zeros((16, 16), np.float32), (0.0, 0.0, 0.0))
    assert names == ["rgb.png", "rgb.png"] and slept == [0.25]  # one retry after the config's backoff
    assert client._http.timeout.read == 5.0
