"""TLS settings of a :class:`uavsim.Client` and the gRPC credentials made from them."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Union

import grpc

__all__ = ["PemLike", "TlsConfig", "channel_credentials"]

#: A PEM given as bytes, as PEM text, or as the path of a file holding it.
PemLike = Union[bytes, str, "os.PathLike[str]"]


@dataclass(frozen=True)
class TlsConfig:
    """TLS settings for :class:`uavsim.Client` (``tls=TlsConfig(...)``).

    Each PEM may be given as bytes, as PEM text, or as a path to a file.

    Attributes:
        ca_cert: CA certificate(s) that sign the server's certificate
            (default: gRPC's bundled roots).
        client_cert: a client certificate chain, for mutual TLS.
        client_key: the client certificate's private key.
        server_name: the name to verify the server's certificate against
            (default: the address's host), e.g. ``"localhost"`` when
            connecting to ``127.0.0.1``.
    """

    ca_cert: PemLike | None = None
    client_cert: PemLike | None = None
    client_key: PemLike | None = None
    server_name: str | None = None


def _pem(value: PemLike | None) -> bytes | None:
    if value is None:
        return None
    if isinstance(value, bytes):
        return value
    text = str(value) if not isinstance(value, str) else value
    if text.lstrip().startswith("-----BEGIN"):
        return text.encode()
    with open(text, "rb") as f:
        return f.read()


def channel_credentials(tls: TlsConfig) -> grpc.ChannelCredentials:
    """The :class:`grpc.ChannelCredentials` of ``tls`` (PEM files are read here).

    Raises:
        ValueError: a client certificate without its key, or a key without its certificate.
    """
    if (tls.client_cert is None) != (tls.client_key is None):
        raise ValueError("TlsConfig: client_cert and client_key go together")
    return grpc.ssl_channel_credentials(
        root_certificates=_pem(tls.ca_cert),
        private_key=_pem(tls.client_key),
        certificate_chain=_pem(tls.client_cert),
    )
