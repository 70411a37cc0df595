//! What each entity of a recording costs (rows, bytes before compression), to see where a
//! recording's size goes: `cargo run --release --example entity_sizes -- FILE.rrd`.

use std::process::ExitCode;

use sidewall::record::Recording;

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1) else {
        eprintln!("usage: entity_sizes FILE.rrd");
        return ExitCode::FAILURE;
    };
    let rec = match Recording::open(std::path::Path::new(&path)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::FAILURE;
        }
    };
    let mut total = 0;
    for (entity, rows, bytes) in rec.entity_sizes() {
        total += bytes;
        println!(
            "{entity:28} {rows:>9} rows {bytes:>11} bytes {:>8.1} B/row",
            bytes as f64 / rows.max(1) as f64
        );
    }
    println!("total {total} bytes");
    ExitCode::SUCCESS
}
