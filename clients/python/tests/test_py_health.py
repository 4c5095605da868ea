"""The server's gRPC health service through grpcio-health-checking, gRPC's own Python
client: Check, and List (gRPC proposal A90) with the server's and the Simulator's status."""

import grpc
import pytest

health_pb2 = pytest.importorskip("grpc_health.v1.health_pb2")
health_pb2_grpc = pytest.importorskip("grpc_health.v1.health_pb2_grpc")

SERVING = health_pb2.HealthCheckResponse.SERVING


def test_check_and_list(address):
    with grpc.insecure_channel(address) as ch:
        stub = health_pb2_grpc.HealthStub(ch)
        assert stub.Check(health_pb2.HealthCheckRequest(service=""), timeout=5).status == SERVING
        listed = stub.List(health_pb2.HealthListRequest(), timeout=5)
        assert {k: v.status for k, v in listed.statuses.items()} == {"": SERVING, "uavsim.v1.Simulator": SERVING}
        with pytest.raises(grpc.RpcError) as err:
            stub.Check(health_pb2.HealthCheckRequest(service="no.such.Service"), timeout=5)
        assert err.value.code() == grpc.StatusCode.NOT_FOUND
