//! Each model-file parser on arbitrary text: the first byte picks the parser (DH-table TOML,
//! URDF, joint-frame JSON), the rest is the file (bytes that are not UTF-8 are replaced). A model
//! or an error, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tellegen_dynamics::Validation;
use tellegen_dynamics::load::{dh, frames_json, urdf};

fuzz_target!(|data: &[u8]| {
    let Some((&which, file)) = data.split_first() else {
        return;
    };
    let text = String::from_utf8_lossy(file);
    let v = Validation::default();
    let _ = match which % 3 {
        0 => dh::from_str(&text, "fuzz.toml", v),
        1 => urdf::from_str(&text, "fuzz.urdf", v),
        _ => frames_json::from_str(&text, "fuzz.json", v),
    };
});
