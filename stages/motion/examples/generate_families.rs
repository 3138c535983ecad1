//! Writes generated families of part variants as one TOML file per part
//! (`spindle_motion::family::variants`: dimension steps, bosses added, the
//! clamp moved, tasks added and removed; every part names its family).
//!
//! ```text
//! cargo run -p spindle-motion --release --example generate_families -- <out_dir> <families> <variants> [seed] [tasks_per_part]
//! ```

use spindle_motion::family::variants::generate_families;
use spindle_motion::generator::{to_toml, GeneratorParams};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: generate_families <out_dir> <families> <variants> [seed] [tasks_per_part]");
        std::process::exit(2);
    }
    let out = PathBuf::from(&args[1]);
    let parse = |i: usize, default: u64| -> u64 {
        args.get(i).map_or(default, |s| {
            s.parse().unwrap_or_else(|_| {
                eprintln!("argument {i} ({s:?}) is not a number");
                std::process::exit(2)
            })
        })
    };
    let (families, variants, seed) = (parse(2, 20) as usize, parse(3, 50) as usize, parse(4, 1));
    let params = GeneratorParams {
        tasks_per_part: parse(5, 20) as usize,
        ..Default::default()
    };
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("{}: {e}", out.display());
        std::process::exit(1);
    }
    let parts = generate_families(families, variants, &params, seed);
    for part in &parts {
        let path = out.join(format!("{}.toml", part.id.0));
        let tmp = path.with_extension("toml.tmp");
        // Write to a temporary name and rename, so no half-written part is left.
        let written = std::fs::write(&tmp, to_toml(part)).and_then(|_| std::fs::rename(&tmp, &path));
        if let Err(e) = written {
            eprintln!("{}: {e}", path.display());
            std::process::exit(1);
        }
    }
    println!(
        "wrote {} parts ({families} families x {variants} variants) to {}",
        parts.len(),
        out.display()
    );
}
