//! Integration tests of dynservo, in one test binary (rerun makes every
//! extra binary expensive to link).

mod alloc;
mod arms;
mod cli_errors;
mod common;
mod detection;
mod figures;
mod filter;
mod fuzz_replay;
mod golden;
mod kinematic_paper;
mod properties;
mod recording;
mod robot;
mod sweep;
mod tracks;
mod validation;
