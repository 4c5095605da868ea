"""Bearer token, TLS and mutual TLS against the real server binary.

Certificates are generated here with the ``openssl`` command line (a CA, a
server leaf for localhost/127.0.0.1, a client leaf, and a client leaf from a
CA the server does not trust); the TLS tests skip when ``openssl`` is absent.
"""

import shutil
import subprocess
import time

import numpy as np
import pytest

import uavsim
from uavsim.testing import find_server_binary

TOKEN = "py-s3cret"


class Server:
    """The binary on 127.0.0.1:0 with extra flags; ``address`` from its first line."""

    def __init__(self, *args):
        self.proc = subprocess.Popen(
            [str(find_server_binary()), "--listen", "127.0.0.1:0", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            stdin=subprocess.DEVNULL,
            text=True,
        )
        line = self.proc.stdout.readline()
        assert line.startswith("uavsim-server listening on "), (line, self.proc.stderr.read())
        self.address = line.split()[-1]
        self.port = int(self.address.rsplit(":", 1)[1])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.proc.terminate()
        assert self.proc.wait(timeout=10) == 0


def exercise(client):
    with client.create_session("fly_to_point", num_worlds=3, seed=2) as s:
        agent = s.join("evader")
        agent.reset()
        res = agent.step(np.full((3, 2), 0.6))
        assert res.observations.shape == (3, 13)
        with agent.stream() as st:
            assert st.step(np.full((3, 2), 0.6)).observations.shape == (3, 13)


def test_token_required(monkeypatch):
    monkeypatch.delenv("UAVSIM_TOKEN", raising=False)
    with Server("--token", TOKEN) as srv:
        with pytest.raises(uavsim.Unauthenticated) as e:
            uavsim.Client(srv.address)
        assert "missing authorization" in e.value.details
        with pytest.raises(uavsim.Unauthenticated):
            uavsim.Client(srv.address, token="wrong")
        with uavsim.Client(srv.address, token=TOKEN) as c:
            exercise(c)
        # $UAVSIM_TOKEN is the default token.
        monkeypatch.setenv("UAVSIM_TOKEN", TOKEN)
        with uavsim.Client(srv.address) as c:
            assert c.server_info().protocol_version == "uavsim.v1"


def openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True)


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    if shutil.which("openssl") is None:
        pytest.skip("no openssl command to generate test certificates")
    d = tmp_path_factory.mktemp("pki")
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    for ca in ("ca", "rogue"):
        openssl(
            "req",
            "-x509",
            *ec,
            "-days",
            "2",
            "-subj",
            f"/CN={ca} test CA",
            "-keyout",
            f"{ca}.key",
            "-out",
            f"{ca}.pem",
            "-addext",
            "basicConstraints=critical,CA:TRUE",
            "-addext",
            "keyUsage=critical,keyCertSign,cRLSign",
            cwd=d,
        )

    def leaf(name, ca, ext):
        openssl("req", *ec, "-subj", f"/CN={name}", "-keyout", f"{name}.key", "-out", f"{name}.csr", cwd=d)
        (d / f"{name}.ext").write_text(ext)
        openssl(
            "x509",
            "-req",
            "-in",
            f"{name}.csr",
            "-CA",
            f"{ca}.pem",
            "-CAkey",
            f"{ca}.key",
            "-CAcreateserial",
            "-days",
            "2",
            "-extfile",
            f"{name}.ext",
            "-out",
            f"{name}.pem",
            cwd=d,
        )

    leaf(
        "server",
        "ca",
        "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=critical,CA:FALSE\n"
        "keyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\n",
    )
    client_ext = "basicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=clientAuth\n"
    leaf("client", "ca", client_ext)
    leaf("intruder", "rogue", client_ext)
    return d


def refused(address, **kw):
    t0 = time.monotonic()
    with pytest.raises(uavsim.UavsimError) as e:
        uavsim.Client(address, connect_timeout=3.0, **kw).server_info()
    assert e.value.code.name in ("UNAVAILABLE", "UNKNOWN", "DEADLINE_EXCEEDED"), e.value
    assert time.monotonic() - t0 < 10


def test_tls_with_token(pki):
    with Server("--token", TOKEN, "--tls-cert", str(pki / "server.pem"), "--tls-key", str(pki / "server.key")) as srv:
        tls = uavsim.TlsConfig(ca_cert=pki / "ca.pem")
        with uavsim.Client(f"localhost:{srv.port}", token=TOKEN, tls=tls) as c:
            exercise(c)
        # By IP, naming the certificate's host; the CA given as PEM bytes.
        by_ip = uavsim.TlsConfig(ca_cert=(pki / "ca.pem").read_bytes(), server_name="localhost")
        with uavsim.Client(srv.address, token=TOKEN, tls=by_ip) as c:
            assert c.server_info().protocol_version == "uavsim.v1"
        with pytest.raises(uavsim.Unauthenticated):
            uavsim.Client(srv.address, tls=by_ip)
        # Plain text to a TLS port, or TLS without trusting the CA: refused.
        refused(srv.address, token=TOKEN)
        refused(f"localhost:{srv.port}", token=TOKEN, tls=True)


def test_mutual_tls(pki):
    args = [
        "--tls-cert",
        str(pki / "server.pem"),
        "--tls-key",
        str(pki / "server.key"),
        "--tls-client-ca",
        str(pki / "ca.pem"),
    ]
    with Server(*args) as srv:
        addr = f"localhost:{srv.port}"
        refused(addr, tls=uavsim.TlsConfig(ca_cert=pki / "ca.pem"))
        refused(
            addr,
            tls=uavsim.TlsConfig(
                ca_cert=pki / "ca.pem", client_cert=pki / "intruder.pem", client_key=pki / "intruder.key"
            ),
        )
        tls = uavsim.TlsConfig(ca_cert=pki / "ca.pem", client_cert=pki / "client.pem", client_key=pki / "client.key")
        with uavsim.Client(addr, tls=tls) as c:
            exercise(c)
        with pytest.raises(ValueError):
            uavsim.Client(addr, tls=uavsim.TlsConfig(ca_cert=pki / "ca.pem", client_cert=pki / "client.pem"))


def test_testing_server_with_a_token(monkeypatch):
    monkeypatch.delenv("UAVSIM_TOKEN", raising=False)
    from uavsim.testing import running_server

    with running_server(token=TOKEN) as srv:
        assert srv.token == TOKEN
        with pytest.raises(uavsim.Unauthenticated):
            uavsim.Client(srv.address)
        with uavsim.Client(srv.address, token=TOKEN) as c:
            exercise(c)
