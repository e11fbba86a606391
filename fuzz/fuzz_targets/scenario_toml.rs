//! The scenario loader and validation on arbitrary text: TOML → `Scenario` (serde through
//! `serde_path_to_error`, `deny_unknown_fields`) → `Scenario::validate`, as `host-sim`'s
//! `from_toml_str` does before the gap law's gain design (`maglev_scenario::from_toml_str`);
//! must return an error or a scenario, never panic. A scenario that validates must serialize
//! back to TOML that loads and validates again.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = maglev_scenario::from_toml_str(text, &[]) else {
        return;
    };
    let again = toml::to_string(s.scenario()).expect("a valid scenario serializes");
    maglev_scenario::from_toml_str(&again, &[]).expect("its TOML loads and validates");
});
