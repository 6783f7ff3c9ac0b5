//! The recording readers (.mot/.sto, .trc, CSV) and the data-table reader. The first byte picks
//! the format, the rest is the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Some((&sel, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let name = match sel % 4 {
        0 => "rec.mot",
        1 => "rec.sto",
        2 => "rec.trc",
        _ => "rec.csv",
    };
    let path = Path::new("/nonexistent-ocp-fuzz").join(name);
    let time = (sel & 0x10 != 0).then_some("t");
    let _ = ocp::motion::read_str(text, &path, time);
    let _ = ocp::problem::parse_table(text, &path);
});
