"""The server's /metrics, read by Python's prometheus_client parsers: the
Prometheus text format 0.0.4 by default (counters typed as counters), and
OpenMetrics when the scrape asks for it, as Prometheus does."""

import re
import time
import urllib.request

import numpy as np
import pytest
from prometheus_client import parser
from prometheus_client.openmetrics import parser as openmetrics

import uavsim
from uavsim.testing import ServerProcess, find_server_binary, free_port


@pytest.fixture(scope="module")
def server():
    port = free_port()
    srv = ServerProcess(find_server_binary(), args=["--metrics-listen", f"127.0.0.1:{port}"])
    srv.start()
    try:
        with uavsim.Client(srv.address) as client, client.create_session("fly_to_point", num_worlds=4, seed=1) as s:
            agent = s.join("evader")
            agent.reset()
            for _ in range(10):
                agent.step(np.full((4, 2), 0.6))
        yield f"http://127.0.0.1:{port}/metrics"
    finally:
        srv.stop()


def scrape(url, accept=None, method="GET"):
    req = urllib.request.Request(url, method=method, headers={"Accept": accept} if accept else {})
    deadline = time.monotonic() + 10
    while True:
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.headers["Content-Type"], r.read().decode()
        except ConnectionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


def test_the_text_format_types_counters_as_counters(server):
    ctype, body = scrape(server, accept="text/plain;version=0.0.4")
    assert ctype.startswith("text/plain; version=0.0.4")
    families = {f.name: f for f in parser.text_string_to_metric_families(body)}
    steps = families["uavsim_steps"]
    assert steps.type == "counter"
    assert [s.value for s in steps.samples if s.name == "uavsim_steps_total"] == [40.0]
    assert families["uavsim_sessions_created"].type == "counter"
    assert families["uavsim_step_duration_seconds"].type == "histogram"
    assert families["uavsim_worlds"].type == "gauge"
    ticks = {s.labels["kind"]: s.value for s in families["uavsim_ticks"].samples}
    assert ticks == {"step": 10.0, "reset": 1.0}


def test_openmetrics_when_asked(server):
    ctype, body = scrape(server, accept="application/openmetrics-text; version=1.0.0,text/plain;q=0.5")
    assert ctype.startswith("application/openmetrics-text")
    families = {f.name: f for f in openmetrics.text_string_to_metric_families(body)}
    assert families["uavsim_steps"].type == "counter"
    assert re.search(r"^# EOF$", body, re.M)


def test_head_has_the_headers_and_no_body(server):
    ctype, body = scrape(server, method="HEAD")
    assert ctype.startswith("text/plain") and body == ""
