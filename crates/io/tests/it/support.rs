//! Shared by the integration tests: deterministic byte-level mutation of
//! files, and the check that a list of bad files are clear errors.

use std::path::Path;

/// Writes each `(name, bytes, want)` into `dir` and loads it with the
/// default options: each must be an error (not a volume, not a panic) whose
/// message says `want` and names the file.
pub fn assert_clear_errors(dir: &Path, cases: Vec<(&str, Vec<u8>, &str)>) {
    for (name, bytes, want) in cases {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        let e = match std::panic::catch_unwind(|| brickcast_io::load(&p, &brickcast_io::LoadOptions::default())) {
            Ok(Ok(_)) => panic!("{name}: loaded a bad file"),
            Ok(Err(e)) => e,
            Err(_) => panic!("{name}: panicked"),
        };
        let msg = e.to_string();
        assert!(msg.contains(want), "{name}: {msg}");
        assert!(msg.contains(name), "{name}: the error does not name the file: {msg}");
    }
}

/// xorshift64*: a tiny deterministic generator, so failures reproduce.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Corrupts `bytes` the way broken files are broken: flipped bytes (mostly
/// in the header), length fields set to extremes, truncation, inserted junk.
pub fn mutate(bytes: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for _ in 0..1 + rng.below(4) {
        if b.len() < 8 {
            break;
        }
        let header = b.len().min(2048);
        match rng.below(5) {
            0 => {
                let i = rng.below(header);
                b[i] = rng.next() as u8;
            }
            1 => {
                let i = rng.below(header.saturating_sub(4));
                let v = [0u32, 1, 0x7FFF_FFFF, 0xFFFF_FFFF, 0xFFFF_FFFE, rng.next() as u32][rng.below(6)];
                b[i..i + 4].copy_from_slice(&v.to_le_bytes());
            }
            2 => b.truncate(rng.below(b.len())),
            3 => {
                let i = rng.below(b.len());
                let junk: Vec<u8> = (0..rng.below(64)).map(|_| rng.next() as u8).collect();
                b.splice(i..i, junk);
            }
            _ => {
                let i = rng.below(b.len());
                b[i] = rng.next() as u8;
            }
        }
    }
    b
}
