//! Reading the files the library is given (scenarios, sweep specs, sweep results): the
//! text of a file, and TOML parsed into a typed, validated configuration. Every error
//! names the file: [`Error::Io`] when it cannot be read, [`Error::Config`] with the TOML
//! parser's message (line, column and the key) when it does not parse into the type.
//!
//! ```
//! use quadbatch::config_file;
//! use std::path::Path;
//!
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Size {
//!     drones: usize,
//! }
//! let at_least_one = |s: &Size, path: &Path| {
//!     if s.drones == 0 {
//!         return Err(quadbatch::Error::invalid("drones", 0, format!("at least 1 ({})", path.display())));
//!     }
//!     Ok(())
//! };
//! let size: Size = config_file::parse("drones = 4", Path::new("size.toml"), at_least_one)?;
//! assert_eq!(size.drones, 4);
//! let err = config_file::parse::<Size>("drone = 4", Path::new("size.toml"), at_least_one)
//!     .err()
//!     .map(|e| e.to_string())
//!     .unwrap_or_default();
//! assert!(err.contains("size.toml") && err.contains("drone"));
//! # Ok::<(), quadbatch::Error>(())
//! ```

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use std::path::Path;

/// The text of the file at `path`; [`Error::Io`] naming it if it cannot be read.
pub fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })
}

/// Parses TOML `text` into a `T` and checks it with `validate` (what the types do not
/// say). `path` is only used in errors: a parse error is [`Error::Config`] naming it,
/// with the parser's message (line, column, the offending key); `validate` is given it
/// for its own.
pub fn parse<T: DeserializeOwned>(
    text: &str,
    path: &Path,
    validate: impl FnOnce(&T, &Path) -> Result<()>,
) -> Result<T> {
    let value: T = toml::from_str(text)
        .map_err(|e| Error::Config { path: path.to_path_buf(), message: e.to_string().trim_end().to_string() })?;
    validate(&value, path)?;
    Ok(value)
}

/// Reads the TOML file at `path` and [`parse`]s it.
pub fn load<T: DeserializeOwned>(path: &Path, validate: impl FnOnce(&T, &Path) -> Result<()>) -> Result<T> {
    parse(&read_text(path)?, path, validate)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Table {
        count: u32,
        name: String,
    }

    fn no_check(_: &Table, _: &Path) -> Result<()> {
        Ok(())
    }

    #[test]
    fn parse_errors_name_the_file_the_line_and_the_key() {
        let path = Path::new("dir/table.toml");
        let ok: Table = parse("count = 3\nname = \"a\"\n", path, no_check).unwrap();
        assert_eq!((ok.count, ok.name.as_str()), (3, "a"));
        let unknown = parse::<Table>("count = 3\nname = \"a\"\ncolour = 1\n", path, no_check).unwrap_err();
        let msg = unknown.to_string();
        assert!(matches!(unknown, Error::Config { ref path, .. } if path == Path::new("dir/table.toml")), "{msg}");
        assert!(msg.starts_with("config `dir/table.toml`: "), "{msg}");
        assert!(msg.contains("line 3") && msg.contains("colour"), "{msg}");
        let wrong_type = parse::<Table>("count = \"three\"\nname = \"a\"\n", path, no_check).unwrap_err().to_string();
        assert!(wrong_type.contains("line 1") && wrong_type.contains("count"), "{wrong_type}");
        let missing = parse::<Table>("count = 3\n", path, no_check).unwrap_err().to_string();
        assert!(missing.contains("name"), "{missing}");
    }

    #[test]
    fn validation_runs_after_parsing_and_its_error_is_returned() {
        let path = Path::new("t.toml");
        let mut seen = None;
        let err = parse::<Table>("count = 0\nname = \"a\"\n", path, |t, p| {
            seen = Some((t.count, p.to_path_buf()));
            Err(Error::invalid("count", t.count, "at least 1"))
        })
        .unwrap_err();
        assert_eq!(seen, Some((0, path.to_path_buf())));
        assert!(matches!(err, Error::InvalidValue { ref field, .. } if field == "count"), "{err}");
        // A parse error never reaches the validation.
        let err = parse::<Table>("count = [", path, |_, _| panic!("validated a table that did not parse")).unwrap_err();
        assert!(matches!(err, Error::Config { .. }), "{err}");
    }

    #[test]
    fn a_missing_file_is_an_io_error_naming_it() {
        let path = Path::new("no/such/dir/scenario.toml");
        let err = load::<Table>(path, no_check).unwrap_err();
        assert!(matches!(err, Error::Io { ref path, .. } if path == Path::new("no/such/dir/scenario.toml")), "{err}");
        assert!(err.to_string().starts_with("no/such/dir/scenario.toml: "), "{err}");
        assert!(matches!(read_text(path), Err(Error::Io { .. })));
    }
}
