"""The allocation census charges each allocation to the crate whose code
asked for it: the nearest physical frame outside the allocator, the
standard library and the generic containers (``bench/allocations.py``)."""

import allocations


def chain(*frames):
    return [f"\t{0x1000 + i:x} {f}" for i, f in enumerate(frames)]


def test_a_vec_grown_by_h2_is_h2s():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "alloc::raw_vec::finish_grow (/srv/uavsim-server)",
        "grow_one<u8> (inlined)",
        "<alloc::vec::Vec<T> as core::clone::Clone>::clone (/srv/uavsim-server)",
        "h2::proto::streams::prioritize::Prioritize::buffer_pending (/srv/uavsim-server)",
        "<hyper::proto::h2::server::Server<T,S,B,E> as core::future::future::Future>::poll (/srv/uavsim-server)",
    )
    assert allocations._owner(frames) == "h2"


def test_inlined_frames_are_not_owners():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "uavsim_server::reply::StepEncoder::step_response (inlined)",
        "<tonic::codec::encode::EncodeBody<S> as http_body::Body>::poll_frame (/srv/uavsim-server)",
    )
    assert allocations._owner(frames) == "tonic"


def test_periodic_chores_are_set_apart():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "uavsim_server::conn::Connections::close_stalled (/srv/uavsim-server)",
        "uavsim_server::chores::every::{{closure}} (/srv/uavsim-server)",
    )
    assert allocations._owner(frames) == "uavsim_server (periodic chores)"


def test_a_chain_of_only_std_and_libc_is_unknown():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "std::thread::Builder::spawn_unchecked (/srv/uavsim-server)",
        "[unknown] ([unknown])",
    )
    assert allocations._owner(frames) == "unknown"


def test_the_future_box_of_the_async_trait_method_is_async_traits():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "alloc::alloc::exchange_malloc (inlined)",
        "<uavsim_server::service::SimulatorService as uavsim_proto::v1::simulator_server::Simulator>::step "
        "(/srv/uavsim-server)",
        "<uavsim_proto::v1::simulator_server::SimulatorServer<T> as tower_service::Service<http::request::Request<B>>>"
        "::call::StepSvc<T> as tonic::server::service::UnaryService<uavsim_proto::v1::StepRequest>>::call::{{closure}} "
        "(/srv/uavsim-server)",
    )
    assert allocations._owner(frames) == "async_trait (tonic's service trait)"


def test_an_allocation_in_the_method_body_is_the_servers():
    frames = chain(
        "__GI___libc_malloc (/usr/lib/x86_64-linux-gnu/libc.so.6)",
        "<uavsim_server::service::SimulatorService as uavsim_proto::v1::simulator_server::Simulator>::step::{{closure}} "
        "(/srv/uavsim-server)",
    )
    assert allocations._owner(frames) == "uavsim_server"
