//! Fuzz target `estimate`: see `dynservo::fuzzing::estimate`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dynservo::fuzzing::estimate(data);
});
