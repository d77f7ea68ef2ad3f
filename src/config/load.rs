//! Reading a case file: TOML text -> table -> `--set` overrides -> [`Case`],
//! with every failure reported as one [`InputError`] line naming the field.

use super::case::Case;
use crate::error::InputError;
use std::path::Path;

/// Read, override and validate a case file.
pub fn load_case(path: &Path, overrides: &[String]) -> Result<Case, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| InputError::new(path, "", format!("cannot read file: {e}")))?;
    parse_case(path, &text, overrides)
}

/// Parse case text (the file name is used in messages only).
pub fn parse_case(path: &Path, text: &str, overrides: &[String]) -> Result<Case, InputError> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e.span().map(|s| format!("line {}", 1 + text[..s.start.min(text.len())].matches('\n').count())).unwrap_or_default();
        InputError::new(path, line, format!("TOML syntax error: {}", e.message()))
    })?;
    for ov in overrides {
        apply_override(path, &mut table, ov)?;
    }
    let value = toml::Value::Table(table);
    let case: Case = serde_path_to_error::deserialize(value).map_err(|e| {
        let field = e.path().to_string();
        let field = if field == "." { String::new() } else { field };
        InputError::new(path, field, e.inner().to_string())
    })?;
    super::validate::validate(path, &case)?;
    super::resources::check(path, &case)?;
    Ok(case)
}

/// Apply `KEY=VALUE` (dotted path, VALUE parsed as a TOML value, or taken as
/// a string when it is not one) to the table.
fn apply_override(path: &Path, table: &mut toml::Table, ov: &str) -> Result<(), InputError> {
    let (key, raw) = ov.split_once('=').ok_or_else(|| InputError::new(path, "--set", format!("`{ov}` is not KEY=VALUE")))?;
    let key = key.trim();
    let raw = raw.trim();
    let value: toml::Value =
        format!("v = {raw}").parse::<toml::Table>().ok().and_then(|mut t| t.remove("v")).unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for (i, part) in parts.iter().enumerate() {
        let last = i + 1 == parts.len();
        if last {
            cur.insert(part.to_string(), value);
            return Ok(());
        }
        // Array element: `species.0.density_kg_m3`.
        let next = cur.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let next = match next {
            toml::Value::Array(arr) => {
                let idx: usize = parts[i + 1].parse().map_err(|_| InputError::new(path, key, format!("`{part}` is a list: give an index after it")))?;
                let len = arr.len();
                let elem = arr.get_mut(idx).ok_or_else(|| InputError::new(path, key, format!("index {idx} out of range (list has {len})")))?;
                if i + 2 == parts.len() {
                    *elem = value;
                    return Ok(());
                }
                return apply_rest(path, key, elem, &parts[i + 2..], value);
            }
            toml::Value::Table(t) => t,
            _ => return Err(InputError::new(path, key, format!("`{part}` is not a table"))),
        };
        cur = next;
    }
    Ok(())
}

fn apply_rest(path: &Path, key: &str, elem: &mut toml::Value, rest: &[&str], value: toml::Value) -> Result<(), InputError> {
    let t = elem.as_table_mut().ok_or_else(|| InputError::new(path, key, "list element is not a table"))?;
    let joined = rest.join(".");
    apply_override(path, t, &format!("{joined}={}", toml_literal(&value)))
}

fn toml_literal(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("{s:?}"),
        other => other.to_string(),
    }
}
