//! Integration tests of dynservo, in one test binary (rerun makes every
//! extra binary expensive to link).

mod alloc;
mod arms;
mod cli_errors;
mod common;
mod corpus;
mod detection;
mod docs;
mod figures;
mod filter;
mod fuzz_replay;
mod golden;
mod kinematic_paper;
mod properties;
mod recording;
mod robot;
mod robot_cmd;
mod sweep;
mod tracks;
mod validation;
