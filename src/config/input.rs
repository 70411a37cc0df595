//! Reading keys: TOML scene files, `--set KEY=VALUE`, and the hints of their error messages.

use std::path::Path;

use super::{ConfigError, KEYS};

/// The reason in a TOML deserialisation error, without the "in `key`" location line that the
/// error adds (the key is named by the caller).
pub(super) fn clean_toml_message(msg: &str) -> String {
    let is_location = |l: &str| l.starts_with("in `") && l.ends_with('`');
    let reason: Vec<&str> = msg
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !is_location(l))
        .collect();
    if reason.is_empty() {
        msg.trim().to_string()
    } else {
        reason.join("; ")
    }
}

/// A "did you mean" hint for a misspelt key.
pub(super) fn suggest(key: &str) -> String {
    let best = KEYS
        .iter()
        .map(|k| (levenshtein(key, k.key), k.key))
        .min_by_key(|x| x.0);
    match best {
        Some((d, k)) if d <= 3 => format!(" (did you mean `{k}`?)"),
        _ => String::new(),
    }
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// Read a TOML scene file into a table of overrides.
pub fn read_scene_file(path: &Path) -> Result<toml::Table, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Read {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    text.parse::<toml::Table>().map_err(|e| ConfigError::Toml {
        path: path.display().to_string(),
        message: clean_toml_message(&e.to_string()),
    })
}

/// Parse `KEY=VALUE` (VALUE in TOML syntax; a bare word is taken as a string).
pub fn parse_set(arg: &str) -> Result<(String, toml::Value), ConfigError> {
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| ConfigError::SetSyntax(arg.to_string()))?;
    let key = key.trim();
    let value = value.trim();
    if key.is_empty() || value.is_empty() {
        return Err(ConfigError::SetSyntax(arg.to_string()));
    }
    let parsed = format!("v = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    Ok((key.to_string(), parsed))
}
