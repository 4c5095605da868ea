"""Generated stubs of ``uavsim.v1`` (``proto/uavsim/v1/uavsim.proto``)."""
