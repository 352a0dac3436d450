//! The helpers every configuration reader shares: reading the text (byte-order mark, UTF-8
//! errors with their line), parsing TOML (no `nan`/`inf`, long quotes cut), the errors that
//! name the file and the dotted key (and the value), bounded counts, 3-vectors, the `version`
//! key and paths relative to the configuration file.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::IoError;

/// Error helper naming a key (dotted, as the user wrote it: `selection.austin.Lambda`).
pub fn key_err(path: &Path, key: &str, message: impl Into<String>) -> IoError {
    IoError::Key { path: path.to_path_buf(), key: key.to_string(), value: None, message: cut_quoted(&message.into()) }
}

/// Error helper naming a key and the value the user wrote there (cut to [`MAX_SHOWN`]
/// characters): `FILE: key = value: message`. This is also how an error of a library's
/// validation (a `CoreError`, `PbmError`, `DemError`) raised after the key was read comes back
/// to the user: `value_err(path, key, value, err)`.
pub fn value_err(path: &Path, key: &str, value: impl std::fmt::Display, message: impl std::fmt::Display) -> IoError {
    IoError::Key {
        path: path.to_path_buf(),
        key: key.to_string(),
        value: Some(cut(&value.to_string())),
        message: cut_quoted(&message.to_string()),
    }
}

/// The longest value shown in a message, in characters; longer ones are cut with an ellipsis.
pub const MAX_SHOWN: usize = 60;

/// `text` cut to [`MAX_SHOWN`] characters with an ellipsis (and the full length) when longer.
pub fn cut(text: &str) -> String {
    let n = text.chars().count();
    if n <= MAX_SHOWN {
        text.to_string()
    } else {
        format!("{}... ({n} characters)", text.chars().take(MAX_SHOWN).collect::<String>())
    }
}

/// `message` with every quoted value ('...' or "...") longer than [`MAX_SHOWN`] cut, and every
/// line cut to a few times that (a parser's message quotes the offending line of the file).
pub fn cut_quoted(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(4 * MAX_SHOWN));
    for (k, line) in message.split('\n').enumerate() {
        if k > 0 {
            out.push('\n');
        }
        let mut rest = line;
        let mut piece = String::new();
        while let Some(open) = rest.find(['\'', '"']) {
            let q = rest.as_bytes()[open] as char;
            piece.push_str(&rest[..=open]);
            rest = &rest[open + 1..];
            match rest.find(q) {
                Some(close) => {
                    piece.push_str(&cut(&rest[..close]));
                    piece.push(q);
                    rest = &rest[close + 1..];
                }
                None => break,
            }
        }
        piece.push_str(rest);
        if piece.chars().count() > 3 * MAX_SHOWN {
            let n = piece.chars().count();
            piece = format!("{}... ({n} characters)", piece.chars().take(3 * MAX_SHOWN).collect::<String>());
        }
        out.push_str(&piece);
    }
    out
}

/// `v` when it is a positive, finite number; otherwise an error naming `key`.
pub fn check_positive(path: &Path, key: &str, v: f64) -> Result<f64, IoError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(key_err(path, key, format!("must be a positive number, got {v}")))
    }
}

/// `v` when it is finite; otherwise an error naming `key`.
pub fn check_finite(path: &Path, key: &str, v: f64) -> Result<f64, IoError> {
    if v.is_finite() { Ok(v) } else { Err(key_err(path, key, format!("must be a finite number, got {v}"))) }
}

/// A count of `key` checked against its limit (`comminute_core::limits`) before anything is
/// sized by it: `FILE: key = value: ... above the limit of max`.
pub fn bounded_count(path: &Path, key: &str, value: usize, max: usize) -> Result<usize, IoError> {
    comminute_core::error::bounded_count(key, value, max)
        .map_err(|_| value_err(path, key, value, format!("is above the limit of {max}")))
}

/// Parses TOML into `T`, with the file named in errors. This is the one place configuration
/// TOML is read, so it also: accepts a UTF-8 byte-order mark (Windows editors write one);
/// refuses `nan` and `inf` in any float key, naming the key (TOML allows them, no setting
/// means them); and cuts long values quoted in the parser's messages.
pub fn parse_toml<T: for<'de> Deserialize<'de>>(path: &Path, text: &str) -> Result<T, IoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let toml_err = |e: toml::de::Error| IoError::Toml { path: path.to_path_buf(), message: cut_quoted(&e.to_string()) };
    let table: toml::Table = toml::from_str(text).map_err(toml_err)?;
    check_floats(path, "", &toml::Value::Table(table))?;
    toml::from_str(text).map_err(toml_err)
}

/// Refuses a non-finite float anywhere under `value` (at dotted key `key`).
fn check_floats(path: &Path, key: &str, value: &toml::Value) -> Result<(), IoError> {
    match value {
        toml::Value::Float(x) if !x.is_finite() => {
            Err(value_err(path, key, x, "must be a finite number (nan and inf are not values of any setting)"))
        }
        toml::Value::Array(a) => {
            a.iter().enumerate().try_for_each(|(k, v)| check_floats(path, &format!("{key}[{k}]"), v))
        }
        toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| {
            let sub = if key.is_empty() { k.clone() } else { format!("{key}.{k}") };
            check_floats(path, &sub, v)
        }),
        _ => Ok(()),
    }
}

/// Reads a text file (TOML or CSV) with the path in errors: a leading UTF-8 byte-order mark is
/// dropped, and a byte that is not UTF-8 is reported with its line and column.
pub fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = std::fs::read(path).map_err(|error| IoError::Io { path: path.to_path_buf(), error })?;
    decode_text(path, bytes)
}

/// The text of `bytes` read from `path` (see [`read_text`]).
pub fn decode_text(path: &Path, bytes: Vec<u8>) -> Result<String, IoError> {
    let bytes = match bytes.strip_prefix(b"\xef\xbb\xbf") {
        Some(rest) => rest.to_vec(),
        None => bytes,
    };
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let before = &e.as_bytes()[..at];
        let line = 1 + before.iter().filter(|&&b| b == b'\n').count() as u64;
        let column = 1 + at - before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
        IoError::Csv {
            path: path.to_path_buf(),
            line,
            message: format!(
                "byte 0x{:02x} at column {column} is not UTF-8 text (save the file as UTF-8)",
                e.as_bytes()[at]
            ),
        }
    })
}

/// Deserialises a 3-vector `[x, y, z]` (`position_m`, `gravity_m_s2`, ...), refusing any other
/// number of components: serde's fixed-size arrays silently drop a fourth.
pub fn vec3<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 3], D::Error> {
    let v = Vec::<f64>::deserialize(d)?;
    <[f64; 3]>::try_from(v.as_slice())
        .map_err(|_| serde::de::Error::custom(format!("a vector has exactly 3 components [x, y, z], got {}", v.len())))
}

/// Checks the `version` key.
pub fn check_version(path: &Path, version: u32) -> Result<(), IoError> {
    if version == 1 {
        Ok(())
    } else {
        Err(key_err(path, "version", format!("unsupported version {version} (this program reads version = 1)")))
    }
}

/// A path relative to a config file's folder (absolute paths are kept).
pub fn relative_to(config: &Path, file: &Path) -> PathBuf {
    if file.is_absolute() { file.to_path_buf() } else { config.parent().unwrap_or(Path::new(".")).join(file) }
}

/// Serde of [`comminute_dem::contact::RollingModel`] by the names configurations use:
/// `edem`, `liggghts` (LIGGGHTS' cdt), `epsd2`, `none` (the enum's own serde names are those of
/// its checkpoints; the command line's come from the same enum through `clap`).
pub mod rolling_model {
    use comminute_dem::contact::RollingModel;
    use serde::{Deserialize, Deserializer, Serializer};

    /// The names, in the order of [`ALL`].
    pub const NAMES: [&str; 4] = ["edem", "liggghts", "epsd2", "none"];
    /// The models.
    pub const ALL: [RollingModel; 4] =
        [RollingModel::Edem, RollingModel::Liggghts, RollingModel::Epsd2, RollingModel::None];

    /// The name of a model.
    pub fn name(m: RollingModel) -> &'static str {
        NAMES[ALL.iter().position(|&a| a == m).expect("every model has a name")]
    }

    /// Serialises a model by its name.
    pub fn serialize<S: Serializer>(m: &RollingModel, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(name(*m))
    }

    /// Deserialises a model from its name.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<RollingModel, D::Error> {
        let text = String::deserialize(d)?;
        NAMES
            .iter()
            .position(|n| *n == text)
            .map(|k| ALL[k])
            .ok_or_else(|| serde::de::Error::unknown_variant(&text, &NAMES))
    }
}
