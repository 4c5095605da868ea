"""open_shards, the sessions behind every environment: the shards replay
one session, a failed open leaves nothing behind, and both roles can be
joined in each shard."""

import numpy as np
import pytest

import uavsim
from uavsim.client.shard import open_shards
from uavsim.testing import HOVER, free_port


def _labelled(client, label):
    return [s for s in client.list_sessions() if s.label == label]


def test_shards_replay_one_session(address, client):
    one = open_shards(address, "evade", 5, ["evader"], seed=11, label="shard-one")
    three = open_shards([address] * 3, "evade", 5, ["evader"], seed=11, label="shard-three")
    try:
        assert [client.get_session(s).spec.num_worlds for s in three.session_ids] == [2, 2, 1]
        a, b = one.agent("evader"), three.agent("evader")
        assert isinstance(b, uavsim.ShardedAgent)
        np.testing.assert_array_equal(a.reset().observations, b.reset().observations)
        for _ in range(5):
            ra, rb = a.step(np.full((5, 2), HOVER)), b.step(np.full((5, 2), HOVER))
            np.testing.assert_array_equal(ra.observations, rb.observations)
    finally:
        one.close()
        three.close()
    assert not _labelled(client, "shard-one") and not _labelled(client, "shard-three")


def test_a_failed_open_closes_what_it_opened(address, client):
    dead = f"127.0.0.1:{free_port()}"
    with pytest.raises(uavsim.Unavailable):
        open_shards([address, dead], "fly_to_point", 4, ["evader"], label="shard-rollback")
    assert not _labelled(client, "shard-rollback")


def test_both_roles_in_each_shard_and_a_ticket_joins(address):
    shards = open_shards(address, "intercept", 2, ["evader", "interceptor"], seed=3)
    try:
        assert shards.sessions[0].spec.agent_roles == (uavsim.Role.EVADER, uavsim.Role.INTERCEPTOR)
        (ticket,) = shards.join_tickets
        assert ticket.startswith(shards.session_ids[0] + ":")
        # A join by ticket reaches the session, whose evader is taken.
        with pytest.raises(uavsim.AlreadyExists):
            open_shards(address, "intercept", 2, ["evader"], session=ticket)
        ev, ic = shards.agent("evader"), shards.agent("interceptor")
        out = uavsim.reset_together([ev, ic], seed=4)
        assert [r.observations.shape for r in out] == [(2, 13), (2, 13)]
    finally:
        shards.close()


def test_arguments_are_checked_before_connecting():
    nowhere = ["127.0.0.1:1", "127.0.0.1:2"]
    with pytest.raises(ValueError, match="single address"):
        open_shards(nowhere, "fly_to_point", 2, ["evader"], session="s:t")
    with pytest.raises(ValueError, match="smaller than the number of servers"):
        open_shards(nowhere, "fly_to_point", 1, ["evader"])
    with pytest.raises(ValueError, match="only the evader role"):
        open_shards(nowhere, "fly_to_point", 2, ["interceptor"])
