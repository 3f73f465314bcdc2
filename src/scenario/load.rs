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
use crate::error::{Error, Result};
use std::path::Path;

/// The message for a key whose value is wrong: "file: key `k`: expected …".
pub(super) fn err(file: &str, key: &str, expected: impl std::fmt::Display) -> Error {
    Error::Input(format!("{file}: key `{key}`: expected {expected}"))
}

/// The key a derived table sets to replace its base's table instead of merging into it.
const REPLACE_KEY: &str = "replace";

/// Parse a `--set` value: TOML if it parses as a value, else a bare string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}

/// Set `key` of `table` to `value`; a new `kind` clears the table first (see the module docs).
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) {
    if key == "kind" && table.get("kind").is_some_and(|k| *k != value) {
        table.clear();
    }
    table.insert(key.to_string(), value);
}

/// Apply `key.path=value` to a TOML table, creating tables on the way.
pub(super) fn apply_override(root: &mut toml::Table, file: &str, spec: &str) -> Result<()> {
    let (path, raw) = spec
        .split_once('=')
        .ok_or_else(|| Error::input(format!("--set {spec}: expected dotted.key=value")))?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(Error::input(format!("--set {spec}: empty key in `{path}`")));
    }
    let mut table = root;
    for (i, k) in keys[..keys.len() - 1].iter().enumerate() {
        // Array elements can be addressed by index: events.0.t_s
        if !table.contains_key(*k) && keys[i + 1].parse::<usize>().is_ok() {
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
        let next = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(a) => {
                let idx: usize = keys[i + 1]
                    .parse()
                    .map_err(|_| err(file, path, format!("an index into the array `{k}`")))?;
                let len = a.len();
                let el = a
                    .get_mut(idx)
                    .ok_or_else(|| err(file, path, format!("an index below {len} into `{k}`")))?;
                if i + 2 == keys.len() {
                    *el = parse_value(raw.trim());
                    return Ok(());
                }
                return apply_override(
                    match el {
                        toml::Value::Table(t) => t,
                        _ => return Err(err(file, path, "a table")),
                    },
                    file,
                    &format!("{}={raw}", keys[i + 2..].join(".")),
                );
            }
            _ => return Err(err(file, path, format!("`{k}` to be a table"))),
        };
        table = next;
    }
    set_key(table, keys[keys.len() - 1], parse_value(raw.trim()));
    Ok(())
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
pub(super) fn deep_merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(mut o)) => {
                let marked = matches!(o.remove(REPLACE_KEY), Some(toml::Value::Boolean(true)));
                let new_kind = o
                    .get("kind")
                    .is_some_and(|kind| b.get("kind") != Some(kind));
                if marked || new_kind {
                    strip_replace(&mut o);
                    *b = o;
                } else {
                    deep_merge(b, o);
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

/// Replace a table's `base = "file"` by the merged contents of that file (recursively).
pub(super) fn resolve_base(
    mut table: toml::Table,
    file: &str,
    dir: &Path,
    depth: usize,
) -> Result<toml::Table> {
    let Some(base) = table.remove("base") else {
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
    let text = std::fs::read_to_string(&path).map_err(|e| {
        err(
            file,
            "base",
            format!("a readable scenario file; {name}: {e}"),
        )
    })?;
    let parent: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::input(format!("{name}: {}", e.message().trim())))?;
    let mut merged = resolve_base(
        parent,
        &name,
        path.parent().unwrap_or(Path::new(".")),
        depth + 1,
    )?;
    deep_merge(&mut merged, table);
    Ok(merged)
}

/// `--set` overrides as the TOML table they describe (for writing a fragment of them).
pub fn table_from_overrides(overrides: &[String]) -> Result<toml::Table> {
    let mut t = toml::Table::new();
    for o in overrides {
        apply_override(&mut t, "--set", o)?;
    }
    Ok(t)
}

/// The keys of a TOML fragment as `--set` overrides (`controller.nn.eta.tau=2.15`), leaving out
/// `base` and `name`: how `--with FILE` applies one file's settings to every scenario of a suite.
pub fn overrides_from(path: &Path) -> Result<Vec<String>> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| Error::input(format!("{name}: cannot read: {e}")))?;
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| Error::input(format!("{name}: {}", e.message().trim())))?;
    fn flatten(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(inner) => flatten(&key, inner, out),
                other => out.push(format!("{key}={other}")),
            }
        }
    }
    let mut out = Vec::new();
    let mut t = table;
    t.remove("base");
    t.remove("name");
    flatten("", &t, &mut out);
    Ok(out)
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rsplit('\n')
        .next()
        .map(|l| l.chars().count())
        .unwrap_or(0)
        + 1;
    (line, col)
}

/// Parse, merge with any base, override and deserialize TOML text (not yet validated).
pub(super) fn parse_text(
    text: &str,
    file: &str,
    dir: Option<&Path>,
    overrides: &[String],
) -> Result<Scenario> {
    let located = |e: &toml::de::Error, key: Option<String>| {
        let at = e
            .span()
            .map(|s| {
                let (l, c) = line_col(text, s.start);
                format!(":{l}:{c}")
            })
            .unwrap_or_default();
        let key = key
            .filter(|k| k != ".")
            .map(|k| format!(" key `{k}`:"))
            .unwrap_or_default();
        Error::input(format!("{file}{at}:{key} {}", e.message().trim()))
    };
    let mut table: toml::Table = text.parse().map_err(|e| located(&e, None))?;
    let has_base = table.contains_key("base");
    if !has_base && overrides.is_empty() {
        // Straight from the text, so that type errors carry line and column.
        let de = toml::Deserializer::parse(text).map_err(|e| located(&e, None))?;
        return serde_path_to_error::deserialize(de)
            .map_err(|e| located(e.inner(), Some(e.path().to_string())));
    }
    if has_base {
        table = resolve_base(table, file, dir.unwrap_or(Path::new(".")), 0)?;
    }
    for o in overrides {
        apply_override(&mut table, file, o)?;
    }
    let note = match (has_base, overrides.is_empty()) {
        (true, true) => " (merged with its base)",
        (false, false) => " (after --set)",
        _ => " (merged with its base, after --set)",
    };
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
        Error::input(format!(
            "{file}{note}: key `{}`: {}",
            e.path(),
            e.inner().to_string().trim()
        ))
    })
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
