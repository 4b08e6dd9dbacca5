//! Fuzz target `urdf`: see `dynservo::fuzzing::urdf`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dynservo::fuzzing::urdf(data);
});
