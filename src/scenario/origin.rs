//! Where each key of a scenario was set: which file of a `base =` chain, at which line and
//! column, or which `--set`. Errors use it to point at the line that set the offending value,
//! whichever file of the chain that is.

use std::collections::BTreeMap;
use std::sync::Arc;
use toml::de::{DeTable, DeValue};

/// Where one key was set.
#[derive(Clone, Debug)]
struct Origin {
    /// The file, or `--set KEY=VALUE`.
    source: Arc<str>,
    /// 1-based line and column in `source`, when it is a file.
    at: Option<(usize, usize)>,
}

/// Where every key of a loaded scenario was set, by dotted path (`arm.lengths_m[1]`, as in error
/// messages). Two scenarios with the same contents are equal wherever their keys came from.
#[derive(Clone, Debug, Default)]
pub struct Origins {
    /// The name the scenario goes by, for keys whose origin is not known.
    file: String,
    keys: BTreeMap<String, Origin>,
}

impl PartialEq for Origins {
    /// Always true: where a value came from is not part of what the scenario is.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// 1-based line and column of a byte offset.
pub(super) fn line_col(text: &str, offset: usize) -> (usize, usize) {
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

/// A text with the offsets of its line starts, so that placing each of a file's keys costs a
/// binary search rather than a scan from the start (quadratic in a file of 10 000 events).
pub(super) struct Lines<'a> {
    text: &'a str,
    /// Byte offset of the start of every line but the first.
    starts: Vec<usize>,
}

impl<'a> Lines<'a> {
    fn new(text: &'a str) -> Self {
        let starts = text.match_indices('\n').map(|(i, _)| i + 1).collect();
        Self { text, starts }
    }

    /// 1-based line and column of a byte offset, as [`line_col`].
    fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = self.starts.partition_point(|&s| s <= offset);
        let start = if line == 0 { 0 } else { self.starts[line - 1] };
        let col = self
            .text
            .get(start..offset)
            .map_or(0, |t| t.chars().count())
            + 1;
        (line + 1, col)
    }
}

impl Origins {
    /// No key known yet; messages name `file`.
    pub fn new(file: &str) -> Self {
        Self {
            file: file.into(),
            keys: BTreeMap::new(),
        }
    }

    /// The name the scenario was loaded under.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The place to name in a message about `key`: `file:line:col` of the file that set it (or,
    /// for a table that only its keys name, the first of them; else its nearest enclosing
    /// table), `file (--set …)` for an override, else the scenario's name.
    pub fn place(&self, key: &str) -> String {
        let show = |o: &Origin| match o.at {
            Some((l, c)) => format!("{}:{l}:{c}", o.source),
            None => format!("{} ({})", self.file, o.source),
        };
        // The key itself, else the first key under it (a table named only by its keys).
        if let Some((_, o)) = self.under(key).next() {
            return show(o);
        }
        let mut k = key;
        loop {
            if let Some(o) = self.keys.get(k) {
                return show(o);
            }
            match k.rfind(['.', '[']) {
                Some(i) => k = &k[..i],
                None => return self.file.clone(),
            }
        }
    }

    /// The keys at or under `prefix`, with their origins, in key order.
    fn under<'a>(&'a self, prefix: &'a str) -> impl Iterator<Item = (&'a String, &'a Origin)> {
        self.keys
            .range(prefix.to_string()..)
            .take_while(move |(k, _)| k.starts_with(prefix))
            .filter(move |(k, _)| {
                k.len() == prefix.len() || matches!(k.as_bytes()[prefix.len()], b'.' | b'[')
            })
    }

    /// Forget every key at or under `prefix` (a table or array replaced wholesale).
    pub(super) fn forget(&mut self, prefix: &str) {
        let under: Vec<String> = self.under(prefix).map(|(k, _)| k.clone()).collect();
        for k in under {
            self.keys.remove(&k);
        }
    }

    /// Record `key` as set by an override (and forget what was under it); `source` says which
    /// (`--set KEY=VALUE`, or `--with FILE: KEY=VALUE`).
    pub(super) fn set_by_override(&mut self, key: &str, source: &str) {
        self.forget(key);
        self.keys.insert(
            key.to_string(),
            Origin {
                source: source.into(),
                at: None,
            },
        );
    }

    /// Record every key of `text` (the file `source`) under `prefix`, over what was known: the
    /// merge of a derived file over its base.
    ///
    /// `replaced(path)` says whether the merge replaces the table or array at `path` wholesale
    /// rather than merging into it; what the base set under it is then forgotten.
    pub(super) fn record_file(
        &mut self,
        text: &str,
        source: &str,
        replaced: &dyn Fn(&str, &DeValue<'_>) -> bool,
    ) {
        let Ok(doc) = DeTable::parse(text) else {
            return;
        };
        let source: Arc<str> = source.into();
        let lines = Lines::new(text);
        self.walk_table(doc.get_ref(), "", &lines, &source, replaced);
    }

    /// [`Origins::record_file`] for a fragment applied with `--with`: every key but its own
    /// `base` and `name`, which it does not apply.
    pub(super) fn record_fragment(
        &mut self,
        text: &str,
        source: &str,
        replaced: &dyn Fn(&str, &DeValue<'_>) -> bool,
    ) {
        let kept: Vec<(String, Origin)> = ["base", "name"]
            .iter()
            .filter_map(|k| self.keys.get(*k).map(|o| (k.to_string(), o.clone())))
            .collect();
        self.record_file(text, source, replaced);
        for k in ["base", "name"] {
            self.keys.remove(k);
        }
        self.keys.extend(kept);
    }

    fn note(&mut self, key: String, text: &Lines<'_>, source: &Arc<str>, offset: usize) {
        self.keys.insert(
            key,
            Origin {
                source: source.clone(),
                at: Some(text.line_col(offset)),
            },
        );
    }

    fn walk_table(
        &mut self,
        t: &DeTable<'_>,
        prefix: &str,
        text: &Lines<'_>,
        source: &Arc<str>,
        replaced: &dyn Fn(&str, &DeValue<'_>) -> bool,
    ) {
        for (k, v) in t.iter() {
            let key = if prefix.is_empty() {
                k.get_ref().to_string()
            } else {
                format!("{prefix}.{}", k.get_ref())
            };
            self.walk_value(key, k.span().start, v.get_ref(), text, source, replaced);
        }
    }

    fn walk_value(
        &mut self,
        key: String,
        offset: usize,
        v: &DeValue<'_>,
        text: &Lines<'_>,
        source: &Arc<str>,
        replaced: &dyn Fn(&str, &DeValue<'_>) -> bool,
    ) {
        match v {
            DeValue::Table(inner) => {
                if replaced(&key, v) {
                    self.forget(&key);
                }
                self.note(key.clone(), text, source, offset);
                self.walk_table(inner, &key, text, source, replaced);
            }
            DeValue::Array(items) => {
                // Arrays replace their base's whole.
                self.forget(&key);
                self.note(key.clone(), text, source, offset);
                for (i, item) in items.iter().enumerate() {
                    let at = format!("{key}[{i}]");
                    self.walk_value(
                        at,
                        item.span().start,
                        item.get_ref(),
                        text,
                        source,
                        replaced,
                    );
                }
            }
            _ => self.note(key, text, source, offset),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indexed_lines_place_every_offset_as_the_scan_does() {
        let text = "a = 1\n# ‖E‖ and η\n\n[arm]\nlengths_m = [1.0, 1.0]\nlast";
        let lines = Lines::new(text);
        for (offset, _) in text.char_indices().chain([(text.len(), ' ')]) {
            assert_eq!(
                lines.line_col(offset),
                line_col(text, offset),
                "at {offset}"
            );
        }
    }

    #[test]
    fn a_key_is_placed_at_the_line_that_set_it_and_a_derived_file_wins() {
        let mut o = Origins::new("derived.toml");
        let base = "[arm]\nlengths_m = [1.0, 1.0]\nmasses_kg = [0.8, 2.4]\n";
        o.record_file(base, "base.toml", &|_, _| false);
        let derived = "base = \"base.toml\"\n[arm]\nmasses_kg = [0.8, -2.4]\n";
        o.record_file(derived, "derived.toml", &|_, _| false);
        assert_eq!(o.place("arm.lengths_m[1]"), "base.toml:2:19");
        assert_eq!(o.place("arm.masses_kg[1]"), "derived.toml:3:19");
        assert_eq!(o.place("arm.masses_kg"), "derived.toml:3:1");
        // An unknown key falls back to its table, then to the file.
        assert_eq!(o.place("arm.q0_rad"), "derived.toml:2:2");
        assert_eq!(o.place("timing.duration_s"), "derived.toml");
        o.set_by_override("arm.masses_kg", "--set arm.masses_kg=[1, 1]");
        assert_eq!(
            o.place("arm.masses_kg[0]"),
            "derived.toml (--set arm.masses_kg=[1, 1])"
        );
    }

    #[test]
    fn a_table_only_an_override_names_is_placed_at_that_override() {
        let mut o = Origins::new("derived.toml");
        o.record_file("[controller]\nscheme = \"u\"\n", "base.toml", &|_, _| false);
        o.set_by_override("controller.pd.kp", "--set controller.pd.kp=300");
        // Not at the `[controller]` header of the base, which never named `pd`.
        assert_eq!(
            o.place("controller.pd"),
            "derived.toml (--set controller.pd.kp=300)"
        );
        assert_eq!(o.place("controller.scheme"), "base.toml:2:1");
        assert_eq!(o.place("controller.nn"), "base.toml:1:2");
    }

    #[test]
    fn a_replaced_table_forgets_what_its_base_set() {
        let mut o = Origins::new("d.toml");
        o.record_file("[io]\ndelay_periods = 1\n", "b.toml", &|_, _| false);
        o.record_file("[io]\nq_noise_rad = 0.1\n", "d.toml", &|k, _| k == "io");
        assert_eq!(o.place("io.delay_periods"), "d.toml:1:2");
        assert_eq!(o.place("io.q_noise_rad"), "d.toml:2:1");
    }
}
