"""Generated protobuf/gRPC stubs of the uavsim protocol (see tools/gen_stubs.py)."""
