//! Reading scenario text: TOML with `base = "other.toml"` inheritance and `--set key=value`
//! overrides, into a [`Scenario`] whose errors name the file, the place, the key and what was
//! expected.
//!
//! Inheritance merges tables key by key; arrays (including `[[events]]`) replace. A table of the
//! derived file replaces its base's table wholesale, rather than merging into it, when
//! - it sets a different `kind` (a `circle` trajectory shares no keys with `joint_sines`), or
//! - it says `replace = true` (the key itself is dropped).
//!
//! The same holds for overrides: `--set trajectory.kind=circle` clears the other trajectory keys,
//! so that the next `--set trajectory.radius_m=…` starts from an empty table.

use super::Scenario;
use super::origin::{Origins, line_col};
use crate::error::{Error, Result};
use std::path::Path;

/// The message for a key whose value is wrong: "file: key `k`: expected …".
pub(super) fn err(file: &str, key: &str, expected: impl std::fmt::Display) -> Error {
    Error::Input(format!("{file}: key `{key}`: expected {expected}"))
}

/// The key a derived table sets to replace its base's table instead of merging into it.
const REPLACE_KEY: &str = "replace";

/// Most dotted parts a `--set` key may have: the deepest key of a scenario has five
/// (`controller.nn.robust.…`), and each part nests a table, which a key thousands deep would
/// nest past the stack.
pub const MAX_KEY_DEPTH: usize = 16;

/// Parse a `--set` value: one TOML value if it parses as one, else a bare string. A value that
/// parses as more than one key (`1\nbogus = 2`) is refused rather than cut short.
fn parse_value(spec: &str, raw: &str) -> Result<toml::Value> {
    let doc = format!("v = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) if t.len() == 1 => Ok(t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into()))),
        Ok(_) => Err(Error::input(format!(
            "--set {}: expected one value after `=`, but it holds more than one key (a newline in the value?)",
            spec.escape_debug()
        ))),
        Err(_) if raw.contains(['\n', '\r']) => Err(Error::input(format!(
            "--set {}: expected a value on one line (a multi-line value must be one TOML value, e.g. an array)",
            spec.escape_debug()
        ))),
        Err(_) => Ok(toml::Value::String(raw.into())),
    }
}

/// Set `key` of `table` to `value`; a new `kind` clears the table first (see the module docs).
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) {
    if key == "kind" && table.get("kind").is_some_and(|k| *k != value) {
        table.clear();
    }
    table.insert(key.to_string(), value);
}

/// Apply `key.path=value` to a TOML table, creating tables on the way; returns the key as error
/// messages write it (`events[0].t_s`).
pub(super) fn apply_override(root: &mut toml::Table, file: &str, spec: &str) -> Result<String> {
    let (path, raw) = spec.split_once('=').ok_or_else(|| {
        Error::input(format!(
            "--set {}: expected dotted.key=value",
            spec.escape_debug()
        ))
    })?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.len() > MAX_KEY_DEPTH {
        return Err(Error::input(format!(
            "--set: expected a key of at most {MAX_KEY_DEPTH} dotted parts, got one of {}",
            keys.len()
        )));
    }
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::input(format!(
            "--set {}: empty key in `{path}`",
            spec.escape_debug()
        )));
    }
    let value = parse_value(spec, raw.trim())?;
    let mut shown = String::new();
    let mut table = root;
    let mut i = 0;
    while i + 1 < keys.len() {
        let k = keys[i];
        if !shown.is_empty() {
            shown.push('.');
        }
        shown.push_str(k);
        // Array elements can be addressed by index: events.0.t_s
        if !table.contains_key(k) && keys[i + 1].parse::<usize>().is_ok() {
            return Err(err(
                file,
                path,
                format!(
                    "an index into an existing array, but there is no `{k}` to index (add the whole entry in the file, or `--set {k}=[...]`)"
                ),
            ));
        }
        let entry = table
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        table = match entry {
            toml::Value::Table(t) => {
                i += 1;
                t
            }
            toml::Value::Array(a) => {
                let idx: usize = keys[i + 1]
                    .parse()
                    .map_err(|_| err(file, path, format!("an index into the array `{k}`")))?;
                let len = a.len();
                let el = a
                    .get_mut(idx)
                    .ok_or_else(|| err(file, path, format!("an index below {len} into `{k}`")))?;
                shown.push_str(&format!("[{idx}]"));
                if i + 2 == keys.len() {
                    *el = value;
                    return Ok(shown);
                }
                i += 2;
                match el {
                    toml::Value::Table(t) => t,
                    _ => return Err(err(file, path, "a table")),
                }
            }
            _ => return Err(err(file, path, format!("`{k}` to be a table"))),
        };
    }
    let last = keys[i];
    if !shown.is_empty() {
        shown.push('.');
    }
    shown.push_str(last);
    set_key(table, last, value);
    Ok(shown)
}

/// Drop every `replace` marker from a table and the tables inside it.
fn strip_replace(t: &mut toml::Table) -> bool {
    let marked = matches!(t.remove(REPLACE_KEY), Some(toml::Value::Boolean(true)));
    for (_, v) in t.iter_mut() {
        if let toml::Value::Table(inner) = v {
            strip_replace(inner);
        }
    }
    marked
}

/// Merge `over` into `base`: tables key by key, anything else replaced; a table that sets another
/// `kind`, or says `replace = true`, replaces the base's table wholesale.
pub fn deep_merge(base: &mut toml::Table, over: toml::Table) {
    merge_noting(base, over, "", &mut Vec::new());
}

/// [`deep_merge`], noting in `replaced` the dotted path of every table replaced wholesale.
fn merge_noting(base: &mut toml::Table, over: toml::Table, at: &str, replaced: &mut Vec<String>) {
    for (k, v) in over {
        let path = if at.is_empty() {
            k.clone()
        } else {
            format!("{at}.{k}")
        };
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(mut o)) => {
                let marked = matches!(o.remove(REPLACE_KEY), Some(toml::Value::Boolean(true)));
                let new_kind = o
                    .get("kind")
                    .is_some_and(|kind| b.get("kind") != Some(kind));
                if marked || new_kind {
                    strip_replace(&mut o);
                    *b = o;
                    replaced.push(path);
                } else {
                    merge_noting(b, o, &path, replaced);
                }
            }
            (_, toml::Value::Table(mut o)) => {
                strip_replace(&mut o);
                base.insert(k, toml::Value::Table(o));
            }
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// A file's text as a TOML table; a syntax error names the file, line and column.
fn parse_file(text: &str, file: &str) -> Result<toml::Table> {
    text.parse().map_err(|e: toml::de::Error| {
        let at = e
            .span()
            .map(|s| {
                let (l, c) = line_col(text, s.start);
                format!(":{l}:{c}")
            })
            .unwrap_or_default();
        Error::input(format!("{file}{at}: {}", e.message().trim()))
    })
}

/// Replace a table's `base = "file"` by the merged contents of that file (recursively), and
/// record in `origins` where each key of the result was set (`text` is the table's own text).
fn resolve_base(
    mut table: toml::Table,
    text: &str,
    file: &str,
    dir: &Path,
    depth: usize,
    origins: &mut Origins,
) -> Result<toml::Table> {
    let Some(base) = table.remove("base") else {
        origins.record_file(text, file, &|_, _| false);
        strip_replace(&mut table);
        return Ok(table);
    };
    let toml::Value::String(rel) = base else {
        return Err(err(
            file,
            "base",
            "a file name (string) relative to this file",
        ));
    };
    if depth > 8 {
        return Err(err(
            file,
            "base",
            "a chain of at most 8 base files (is there a cycle?)",
        ));
    }
    let path = dir.join(&rel);
    let name = path.display().to_string();
    let parent_text =
        crate::input::read_text(&path, crate::input::MAX_TEXT_BYTES, "a scenario file")
            .map_err(|e| err(file, "base", format!("a readable scenario file; {e}")))?;
    let parent = parse_file(&parent_text, &name)?;
    let mut merged = resolve_base(
        parent,
        &parent_text,
        &name,
        path.parent().unwrap_or(Path::new(".")),
        depth + 1,
        origins,
    )?;
    let mut replaced = Vec::new();
    merge_noting(&mut merged, table, "", &mut replaced);
    origins.record_file(text, file, &|k, _| replaced.iter().any(|r| r == k));
    Ok(merged)
}

/// Overrides as the TOML table they describe (for writing a fragment of them): each `--set`,
/// and each fragment of [`overrides_from`] merged whole.
pub fn table_from_overrides(overrides: &[String]) -> Result<toml::Table> {
    let mut t = toml::Table::new();
    for o in overrides {
        match source_of(o) {
            (Some(file), text) => {
                deep_merge(&mut t, fragment_table(text, file)?);
            }
            (None, spec) => {
                apply_override(&mut t, "--set", spec)?;
            }
        }
    }
    Ok(t)
}

/// Between a fragment's file name and its text, in the override that [`overrides_from`] makes
/// of it: `FILE\0TEXT`. No command-line argument can hold a NUL byte, so a `--set` never
/// carries one.
const FROM_FILE: char = '\0';

/// The fragment file an override holds (`--with FILE`) and its text, or `None` and the
/// `key=value` of a `--set`.
fn source_of(o: &str) -> (Option<&str>, &str) {
    match o.split_once(FROM_FILE) {
        Some((file, text)) => (Some(file), text),
        None => (None, o),
    }
}

/// An override as a user reads it: `key=value` for a `--set`, `--with FILE` for a fragment.
pub fn shown_override(o: &str) -> String {
    match source_of(o) {
        (Some(file), _) => format!("--with {file}"),
        (None, spec) => spec.to_string(),
    }
}

/// A fragment's text as the table it applies: all of it but `base` and `name`.
fn fragment_table(text: &str, file: &str) -> Result<toml::Table> {
    let mut t = parse_file(text, file)?;
    t.remove("base");
    t.remove("name");
    Ok(t)
}

/// A TOML fragment as one override: how `--with FILE` applies one file's settings (all but
/// `base` and `name`) to every scenario of a suite. The fragment is merged whole over each
/// scenario, after its `base =` chain and before the `--set`s, as a derived file is merged over
/// its base: tables key by key, a table with another `kind` (or `replace = true`) replacing the
/// scenario's. Errors about its values name the fragment, its line and its column.
pub fn overrides_from(path: &Path) -> Result<Vec<String>> {
    let name = path.display().to_string();
    let text = crate::input::read_text(path, crate::input::MAX_TEXT_BYTES, "a scenario fragment")?;
    // Parsed here too, so that a fragment with a syntax error is refused before any scenario.
    fragment_table(&text, &name)?;
    Ok(vec![format!("{name}{FROM_FILE}{text}")])
}

/// Parse, merge with any base, override and deserialize TOML text (not yet validated). Errors
/// name the place that set the offending key (see [`Origins`]).
pub(super) fn parse_text(
    text: &str,
    file: &str,
    dir: Option<&Path>,
    overrides: &[String],
) -> Result<Scenario> {
    let mut origins = Origins::new(file);
    let table = parse_file(text, file)?;
    let mut table = resolve_base(
        table,
        text,
        file,
        dir.unwrap_or(Path::new(".")),
        0,
        &mut origins,
    )?;
    for o in overrides {
        match source_of(o) {
            (Some(fragment), text) => {
                let mut replaced = Vec::new();
                merge_noting(
                    &mut table,
                    fragment_table(text, fragment)?,
                    "",
                    &mut replaced,
                );
                origins.record_fragment(text, fragment, &|k, _| replaced.iter().any(|r| r == k));
            }
            (None, spec) => {
                let key = apply_override(&mut table, file, spec)?;
                origins.set_by_override(&key, &format!("--set {}", crate::text::clip(spec)));
            }
        }
    }
    from_table(table, origins)
}

/// The table at a path of error messages (`trajectory`, `events[3]`), if there is one.
fn table_at<'a>(root: &'a mut toml::Table, path: &str) -> Option<&'a mut toml::Table> {
    let (name, index) = match path.split_once('[') {
        Some((name, rest)) => (name, Some(rest.strip_suffix(']')?.parse::<usize>().ok()?)),
        None => (path, None),
    };
    let v = root.get_mut(name)?;
    let v = match index {
        Some(i) => v.as_array_mut()?.get_mut(i)?,
        None => v,
    };
    v.as_table_mut()
}

/// The key inside the table at `path` that an error there is about, when serde cannot say: a
/// `kind`-tagged table (`[trajectory]`, an `[[events]]` entry) is read whole before its
/// fields, so its errors carry only the table's path. The culprit is the key whose removal
/// changes the error (a wrong type becomes "missing field", or no error at all).
fn culprit(root: &toml::Table, path: &str) -> Option<String> {
    let error_at = |t: toml::Table| {
        serde_path_to_error::deserialize::<_, Scenario>(toml::Value::Table(t))
            .err()
            .map(|e| (e.path().to_string(), e.inner().to_string()))
    };
    let mut probe = root.clone();
    let keys: Vec<String> = table_at(&mut probe, path)?
        .keys()
        .filter(|k| *k != "kind")
        .cloned()
        .collect();
    if keys.len() > 64 {
        return None;
    }
    let before = error_at(root.clone());
    keys.into_iter().find(|k| {
        let mut without = root.clone();
        if let Some(t) = table_at(&mut without, path) {
            t.remove(k);
        }
        error_at(without) != before
    })
}

/// True for the path of a `kind`-tagged table, whose errors [`culprit`] places.
fn is_tagged(path: &str) -> bool {
    path == "trajectory" || (path.starts_with("events[") && path.ends_with(']'))
}

/// A merged table as a scenario: each controller's own table is kept as written (the registry
/// reads it), the rest is deserialized.
pub(super) fn from_table(mut table: toml::Table, origins: Origins) -> Result<Scenario> {
    let mut tables = std::collections::BTreeMap::new();
    if let Some(toml::Value::Table(c)) = table.get_mut("controller") {
        let keys: Vec<String> = c
            .iter()
            .filter(|(_, v)| v.is_table())
            .map(|(k, _)| k.clone())
            .collect();
        for k in keys {
            if let Some(toml::Value::Table(t)) = c.remove(&k) {
                tables.insert(k, t);
            }
        }
    }
    let kept = table.clone();
    let mut sc: Scenario =
        serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
            let key = e.path().to_string();
            let key = if key == "." { String::new() } else { key };
            let missing = e.inner().to_string().starts_with("missing field");
            let inner = (is_tagged(&key) && !missing)
                .then(|| culprit(&kept, &key))
                .flatten();
            let key = match inner {
                Some(inner) => format!("{key}.{inner}"),
                None => key,
            };
            let named = if key.is_empty() {
                String::new()
            } else {
                format!(" key `{key}`:")
            };
            Error::input(format!(
                "{}:{named} {}",
                origins.place(&key),
                crate::text::with_suggestion(e.inner().to_string().trim())
            ))
        })?;
    sc.controller.tables = tables;
    sc.origins = origins;
    sc.fill_link_defaults();
    Ok(sc)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        s.parse().unwrap()
    }

    #[test]
    fn a_new_kind_replaces_the_base_table_and_the_same_kind_merges() {
        let mut base =
            table("[trajectory]\nkind = \"joint_sines\"\njoints = [1]\n[arm]\na = 1\nb = 2\n");
        deep_merge(
            &mut base,
            table("[trajectory]\nkind = \"circle\"\nradius_m = 0.3\n[arm]\nb = 3\n"),
        );
        assert_eq!(
            base,
            table("[trajectory]\nkind = \"circle\"\nradius_m = 0.3\n[arm]\na = 1\nb = 3\n")
        );
        let mut same = table("[trajectory]\nkind = \"circle\"\nradius_m = 0.3\nperiod_s = 8\n");
        deep_merge(
            &mut same,
            table("[trajectory]\nkind = \"circle\"\nradius_m = 0.2\n"),
        );
        assert_eq!(
            same,
            table("[trajectory]\nkind = \"circle\"\nradius_m = 0.2\nperiod_s = 8\n")
        );
    }

    #[test]
    fn replace_true_drops_the_base_table_and_the_marker() {
        let mut base = table("[io]\ndelay_periods = 1\nq_noise_rad = 0.1\n");
        deep_merge(
            &mut base,
            table("[io]\nreplace = true\nq_noise_rad = 0.2\n"),
        );
        assert_eq!(base, table("[io]\nq_noise_rad = 0.2\n"));
    }

    #[test]
    fn setting_a_new_kind_clears_the_table() {
        let mut t = table("[trajectory]\nkind = \"joint_sines\"\njoints = [1]\n");
        apply_override(&mut t, "f", "trajectory.kind=\"circle\"").unwrap();
        apply_override(&mut t, "f", "trajectory.radius_m=0.3").unwrap();
        assert_eq!(
            t,
            table("[trajectory]\nkind = \"circle\"\nradius_m = 0.3\n")
        );
    }
}
