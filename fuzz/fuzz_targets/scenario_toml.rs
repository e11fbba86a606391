//! The scenario parser and validation on arbitrary text: TOML → `Scenario` (serde, with the
//! config's `deny_unknown_fields`) → `Scenario::validate`, as `host-sim`'s `from_toml_str`
//! does before the gap law's gain design; must return an error or a scenario, never panic.
//! A scenario that validates must serialize back to TOML that parses and validates again.
#![no_main]

use libfuzzer_sys::fuzz_target;
use maglev_scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = toml::from_str::<Scenario>(text) else {
        return;
    };
    if s.validate().is_err() {
        return;
    }
    let again = toml::to_string(&s).expect("a valid scenario serializes");
    let back: Scenario = toml::from_str(&again).expect("its TOML parses");
    back.validate().expect("and validates");
});
