//! Any byte string, opened as a recording: an error or a partial read, never a panic,
//! never an unbounded allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("sonopeen-fuzz-{}.mcap", std::process::id()));
    if std::fs::write(&path, data).is_err() {
        return;
    }
    if let Ok(rec) = sonopeen_record::Recording::open(&path) {
        let _ = rec.info();
        let _ = rec.replay().take_while(|e| e.is_ok()).count();
        let _ = rec.states_at(&[0.0, 0.01]);
    }
});
