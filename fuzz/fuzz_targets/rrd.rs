//! Fuzz target `rrd`: see `dynservo::fuzzing::rrd`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = dynservo::fuzzing::rrd(data);
});
