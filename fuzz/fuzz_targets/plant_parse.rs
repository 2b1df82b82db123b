//! The plant-file parser and validator on arbitrary UTF-8 text. A plant
//! that validates also serialises back (`Plant::to_toml`, used by
//! `simulate`) to text that parses to the same plant.
#![no_main]
use forensics::plant::Plant;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(p) = Plant::parse(text) {
        let again = Plant::parse(&p.to_toml()).unwrap_or_else(|e| panic!("to_toml output does not parse: {e}"));
        assert_eq!(again, p, "to_toml round trip changed the plant");
    }
});
