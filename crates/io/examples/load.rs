//! Loads any input brickcast-io reads and prints what it found:
//! `cargo run --release -p brickcast-io --example load -- PATH [--series UID] [--frame N]`.
//! Used to measure load time and peak memory (`/usr/bin/time -v`).

use std::path::PathBuf;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let mut opts = brickcast_io::LoadOptions::default();
    while let Some(a) = args.next() {
        match a.as_str() {
            "--series" => opts.series = args.next(),
            "--frame" => opts.frame = args.next().and_then(|f| f.parse().ok()),
            _ => path = Some(PathBuf::from(a)),
        }
    }
    let Some(path) = path else {
        eprintln!("usage: load PATH [--series UID] [--frame N]");
        std::process::exit(2);
    };
    let t = Instant::now();
    match brickcast_io::load(&path, &opts) {
        Ok(l) => {
            let v = &l.volume;
            let g = v.geometry();
            println!("loaded {} in {:.3} s", path.display(), t.elapsed().as_secs_f64());
            println!(
                "format {} dtype {} modality {:?} description {:?}",
                l.info.format, l.info.dtype, l.info.modality, l.info.description
            );
            println!("dims {:?} spacing {:?}", v.dims(), g.spacing);
            println!("origin {:?}", g.origin);
            println!("direction {:?}", g.direction.m);
            println!("mapping {:?} value range {:?}", v.mapping(), v.value_range());
            for n in &l.info.notes {
                println!("note: {n}");
            }
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}
