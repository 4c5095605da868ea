//! Arbitrary bytes as a CreateSessionRequest and a sequence of stream
//! requests, driven through the real service (validation, tick barrier,
//! stepping); see uavsim_server::harness for the layout and invariants.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    uavsim_server::harness::run(data);
});
