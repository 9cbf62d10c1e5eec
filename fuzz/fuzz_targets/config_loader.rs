//! The daemon's configuration loader on arbitrary text: never a panic; a rejection names the
//! file and a field.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use tire_daemon::config::{Config, ConfigFileError, Origin};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = Path::new("fuzz.toml");
    let result = Config::from_toml(text, path)
        .and_then(|c| c.validate(&Origin::File(path.to_owned())).map(|()| c));
    match result {
        Ok(_) => {}
        Err(e @ (ConfigFileError::Parse { .. } | ConfigFileError::Invalid { .. })) => {
            assert!(e.to_string().contains("fuzz.toml"), "{e}");
        }
        Err(e) => panic!("unexpected error kind: {e:?}"),
    }
});
