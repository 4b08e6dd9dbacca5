//! Fuzz target `scenario`: see `dynservo::fuzzing::scenario`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dynservo::fuzzing::scenario(data);
});
