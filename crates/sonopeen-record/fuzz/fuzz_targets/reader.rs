//! Any byte string, opened as a recording: an error or a partial read, never a panic,
//! never an unbounded allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The reader maps a file; a file in memory (/dev/shm) keeps each input cheap.
    let shm = std::path::Path::new("/dev/shm");
    let dir = if shm.is_dir() { shm.to_path_buf() } else { std::env::temp_dir() };
    let path = dir.join(format!("sonopeen-fuzz-{}.mcap", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(rec) = sonopeen_record::Recording::open(&path) {
        let _ = rec.info();
        let _ = rec.replay().take_while(|e| e.is_ok()).count();
        let _ = rec.states_at(&[0.0, 0.01]);
    }
});
