//! Arbitrary bytes decoded as every request type of uavsim.v1.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    uavsim_server::harness::decode_all(data);
});
