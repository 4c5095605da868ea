"""Generated stubs: the ``uavsim`` proto package."""
