//! What the recording tests and the recording timing tools (benches/tools.rs, which includes
//! this file by path) both set up: a scene at its defaults, run options, a recorder's config.
#![allow(dead_code)]

use sidewall::record::RecordConfig;
use sidewall::run::RunOptions;
use sidewall::scene::{build, find, Setup};

/// Scene `scene` at its defaults.
pub fn default_setup(scene: &str) -> Setup {
    let info = find(scene).expect("a scene");
    build(info, &(info.defaults)()).expect("its defaults build")
}

/// A run of `duration_s` simulated seconds with frames at `frame_rate` per second.
pub fn options(duration_s: f64, frame_rate: f64) -> RunOptions {
    RunOptions {
        frame_rate,
        ..RunOptions::new(duration_s)
    }
}

/// A recording to the file `out`, frames at `frame_rate`, every collision logged.
pub fn config(out: &std::path::Path, frame_rate: f64) -> RecordConfig {
    RecordConfig {
        out: Some(out.to_path_buf()),
        connect: None,
        frame_rate,
        log_events: true,
        ..RecordConfig::default()
    }
}
