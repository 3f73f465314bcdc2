//! A controller table whose schema is its defaults ([`TableSpec::typed_by_defaults`]): the
//! checks and the reading that stand in for a Rust type with `deny_unknown_fields`.
//!
//! [`TableSpec::typed_by_defaults`]: super::TableSpec::typed_by_defaults

use crate::scenario::validate::Check;

/// The kind of a TOML value, in words.
fn kind(v: &toml::Value) -> &'static str {
    match v {
        toml::Value::String(_) => "a string",
        toml::Value::Integer(_) => "an integer",
        toml::Value::Float(_) => "a number",
        toml::Value::Boolean(_) => "a boolean",
        toml::Value::Datetime(_) => "a date",
        toml::Value::Array(_) => "a list",
        toml::Value::Table(_) => "a table",
    }
}

/// Whether `given` may stand where `default` is: the same kind, or an integer for a float.
fn same_kind(given: &toml::Value, default: &toml::Value) -> bool {
    use toml::Value as V;
    matches!(
        (given, default),
        (V::String(_), V::String(_))
            | (V::Integer(_), V::Integer(_) | V::Float(_))
            | (V::Float(_), V::Float(_))
            | (V::Boolean(_), V::Boolean(_))
            | (V::Datetime(_), V::Datetime(_))
            | (V::Array(_), V::Array(_))
            | (V::Table(_), V::Table(_))
    )
}

/// Check `given` (a table at `path`) against the table `schema` of defaults: every key known,
/// every value of its default's kind (a list's items of its first item's kind), tables within.
pub(super) fn conforms(path: &str, given: &toml::Table, schema: &toml::Table) -> Check {
    for (k, v) in given {
        let key = format!("{path}.{k}");
        let Some(d) = schema.get(k) else {
            let known: Vec<&str> = schema.keys().map(String::as_str).collect();
            return Err(crate::scenario::validate::bad(
                key,
                format!(
                    "one of the keys of the controller's defaults ({}), got the unknown key `{k}`{}",
                    known.join(", "),
                    crate::text::suggest(k, known.iter().copied())
                ),
            ));
        };
        conforms_value(&key, v, d)?;
    }
    Ok(())
}

/// [`conforms`] for one value.
fn conforms_value(key: &str, v: &toml::Value, d: &toml::Value) -> Check {
    if !same_kind(v, d) {
        return Err(crate::scenario::validate::bad(
            key,
            format!("{} (as its default, {d}), got {}", kind(d), kind(v)),
        ));
    }
    match (v, d) {
        (toml::Value::Table(g), toml::Value::Table(s)) => conforms(key, g, s),
        (toml::Value::Array(g), toml::Value::Array(s)) => match s.first() {
            Some(first) => g
                .iter()
                .enumerate()
                .try_for_each(|(i, x)| conforms_value(&format!("{key}[{i}]"), x, first)),
            None => Ok(()),
        },
        _ => Ok(()),
    }
}

/// Read `t` as the types of `schema`: an integer where the default is a float becomes a float.
pub(super) fn as_types_of(t: &mut toml::Table, schema: &toml::Table) {
    for (k, v) in t.iter_mut() {
        if let Some(d) = schema.get(k) {
            as_type_of(v, d);
        }
    }
}

/// [`as_types_of`] for one value.
fn as_type_of(v: &mut toml::Value, d: &toml::Value) {
    use toml::Value as V;
    match (v, d) {
        (v @ V::Integer(_), V::Float(_)) => {
            let i = v.as_integer().expect("an integer");
            *v = V::Float(i as f64);
        }
        (V::Table(t), V::Table(s)) => as_types_of(t, s),
        (V::Array(a), V::Array(s)) => {
            if let Some(first) = s.first() {
                a.iter_mut().for_each(|x| as_type_of(x, first));
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        s.parse().unwrap()
    }

    #[test]
    fn a_table_typed_by_its_defaults_refuses_what_a_rust_table_would() {
        let schema = table("kp = 1.0\nn = 3\nname = \"a\"\ngains = [1.0, 2.0]\n[inner]\nk = 0.5\n");
        let ok = |s: &str| conforms("controller.p", &table(s), &schema);
        assert!(ok("kp = 5000\nn = 4\ngains = [1, 2.5]\n[inner]\nk = 1").is_ok());
        let msg = |s: &str| ok(s).unwrap_err();
        let b = msg("kq = 2");
        assert_eq!(b.key, "controller.p.kq");
        assert!(
            b.message.contains("unknown key `kq`")
                && b.message.contains("gains, inner, kp, n, name"),
            "{}",
            b.message
        );
        assert!(msg("kpp = 1.0").message.contains("did you mean `kp`?"));
        let b = msg("kp = \"fast\"");
        assert_eq!(
            (b.key.as_str(), b.message.as_str()),
            (
                "controller.p.kp",
                "expected a number (as its default, 1.0), got a string"
            )
        );
        assert_eq!(
            msg("n = 2.5").message,
            "expected an integer (as its default, 3), got a number"
        );
        assert_eq!(msg("gains = [1.0, \"x\"]").key, "controller.p.gains[1]");
        assert_eq!(msg("[inner]\nj = 1").key, "controller.p.inner.j");
        // An integer where the default is a float is read as that float.
        let mut t = table("kp = 5000\ngains = [1, 2]\nn = 4\n[inner]\nk = 2\n");
        as_types_of(&mut t, &schema);
        assert_eq!(
            t,
            table("kp = 5000.0\ngains = [1.0, 2.0]\nn = 4\n[inner]\nk = 2.0\n")
        );
    }
}
