//! Fuzz target `sweep`: see `dynservo::fuzzing::sweep`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dynservo::fuzzing::sweep(data);
});
