//! `scenario.md`: every scenario key. The keys, their types and meanings come from the serde types
//! of the file format, read from the source with `syn` (starting at `Scenario` and at every
//! struct whose doc names a `[controller.KEY]` table); the defaults from the serde attributes, the
//! paper scenario and the controllers' default tables; the allowed range from the validator
//! itself: each number is set to −1, 0, 2 and 10⁹ on a scenario that sets its table, and the
//! page quotes what the validator says it expected.

use armlab::registry::Registry;
use armlab::scenario::Scenario;
use std::collections::BTreeMap;
use std::path::Path;
use syn::{Attribute, Fields, GenericArgument, Item, PathArguments, Type};

/// A serde type of the source.
enum Decl {
    Struct {
        doc: String,
        fields: Vec<FieldDecl>,
    },
    Enum {
        tag: Option<String>,
        variants: Vec<Variant>,
        default: Option<String>,
    },
}

/// One variant of a serde enum.
struct Variant {
    name: String,
    doc: String,
    /// Its named fields, or the struct a newtype variant wraps (as one field with an empty key).
    fields: Vec<FieldDecl>,
}

/// One field of a serde struct or variant.
struct FieldDecl {
    key: String,
    doc: String,
    ty: Type,
    /// `#[serde(default)]` (`Some(None)`) or `#[serde(default = "f")]` (`Some(Some(f))`).
    default: Option<Option<String>>,
}

/// One row of the page.
struct Row {
    key: String,
    ty: String,
    doc: String,
    default: String,
    numeric: bool,
    probe: bool,
    /// The tag key and value of the enum variant the key belongs to.
    variant: Option<(String, String)>,
}

/// The doc comment of an item, as one line.
pub fn doc_of(attrs: &[Attribute]) -> String {
    let mut lines = Vec::new();
    for a in attrs {
        if let syn::Meta::NameValue(nv) = &a.meta
            && nv.path.is_ident("doc")
            && let syn::Expr::Lit(l) = &nv.value
            && let syn::Lit::Str(s) = &l.lit
        {
            lines.push(s.value().trim().to_string());
        }
    }
    let text = lines.join(" ");
    // Rustdoc links read as plain code here.
    text.replace("[`", "`")
        .replace("`]", "`")
        .split(" (see `")
        .next()
        .unwrap()
        .trim()
        .to_string()
}

fn derives_deserialize(attrs: &[Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("derive") && {
            let mut found = false;
            let _ = a.parse_nested_meta(|m| {
                found |= m
                    .path
                    .segments
                    .last()
                    .is_some_and(|s| s.ident == "Deserialize");
                Ok(())
            });
            found
        }
    })
}

/// The serde attributes of an item or field: (key, value) pairs, value "" for a bare word.
fn serde_attrs(attrs: &[Attribute]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for a in attrs.iter().filter(|a| a.path().is_ident("serde")) {
        let _ = a.parse_nested_meta(|m| {
            let key = m
                .path
                .get_ident()
                .map(|i| i.to_string())
                .unwrap_or_default();
            let value = match m.value() {
                Ok(v) => v
                    .parse::<syn::LitStr>()
                    .map(|s| s.value())
                    .unwrap_or_default(),
                Err(_) => String::new(),
            };
            out.push((key, value));
            Ok(())
        });
    }
    out
}

/// A variant's name under serde's `rename_all`.
fn renamed(name: &str, rule: Option<&str>) -> String {
    match rule {
        Some("snake_case") => snake(name),
        Some("lowercase") => name.to_lowercase(),
        Some("kebab-case") => snake(name).replace('_', "-"),
        _ => name.to_string(),
    }
}

fn snake(name: &str) -> String {
    let mut s = String::new();
    for (i, c) in name.chars().enumerate() {
        if c.is_uppercase() && i > 0 {
            s.push('_');
        }
        s.extend(c.to_lowercase());
    }
    s
}

fn fields_of(fields: &Fields) -> Vec<FieldDecl> {
    let mut out = Vec::new();
    for f in fields {
        let attrs = serde_attrs(&f.attrs);
        if attrs
            .iter()
            .any(|(k, _)| k == "skip" || k == "skip_deserializing")
        {
            continue;
        }
        let key = attrs
            .iter()
            .find(|(k, _)| k == "rename")
            .map(|(_, v)| v.clone())
            .or_else(|| f.ident.as_ref().map(|i| i.to_string()))
            .unwrap_or_default();
        let default = attrs
            .iter()
            .find(|(k, _)| k == "default")
            .map(|(_, v)| (!v.is_empty()).then(|| v.clone()));
        out.push(FieldDecl {
            key,
            doc: doc_of(&f.attrs),
            ty: f.ty.clone(),
            default,
        });
    }
    out
}

/// Every serde type under `src/`, by name, and every function's body, by name (for defaults).
struct Source {
    decls: BTreeMap<String, Decl>,
    fns: BTreeMap<String, String>,
    aliases: BTreeMap<String, Type>,
}

impl Source {
    fn read() -> Self {
        let mut src = Source {
            decls: BTreeMap::new(),
            fns: BTreeMap::new(),
            aliases: BTreeMap::new(),
        };
        let mut files = Vec::new();
        walk(&super::root().join("src"), "rs", &mut files);
        files.sort();
        for f in files {
            let text = std::fs::read_to_string(&f).unwrap();
            let file = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
            src.items(&file.items);
        }
        src
    }

    fn items(&mut self, items: &[Item]) {
        for item in items {
            match item {
                Item::Struct(s) if derives_deserialize(&s.attrs) => {
                    let decl = Decl::Struct {
                        doc: doc_of(&s.attrs),
                        fields: fields_of(&s.fields),
                    };
                    self.decls.insert(s.ident.to_string(), decl);
                }
                Item::Enum(e) if derives_deserialize(&e.attrs) => {
                    let attrs = serde_attrs(&e.attrs);
                    let tag = attrs
                        .iter()
                        .find(|(k, _)| k == "tag")
                        .map(|(_, v)| v.clone());
                    let rename_all = attrs
                        .iter()
                        .find(|(k, _)| k == "rename_all")
                        .map(|(_, v)| v.clone());
                    let variants = e
                        .variants
                        .iter()
                        .map(|v| Variant {
                            name: renamed(&v.ident.to_string(), rename_all.as_deref()),
                            doc: doc_of(&v.attrs),
                            fields: fields_of(&v.fields),
                        })
                        .collect();
                    let default = e
                        .variants
                        .iter()
                        .find(|v| v.attrs.iter().any(|a| a.path().is_ident("default")))
                        .map(|v| renamed(&v.ident.to_string(), rename_all.as_deref()));
                    self.decls.insert(
                        e.ident.to_string(),
                        Decl::Enum {
                            tag,
                            variants,
                            default,
                        },
                    );
                }
                Item::Fn(f) if f.sig.inputs.is_empty() && f.block.stmts.len() == 1 => {
                    if let syn::Stmt::Expr(syn::Expr::Lit(l), None) = &f.block.stmts[0] {
                        let v = match &l.lit {
                            syn::Lit::Float(x) => x.base10_digits().to_string(),
                            syn::Lit::Int(x) => x.base10_digits().to_string(),
                            syn::Lit::Bool(b) => b.value.to_string(),
                            _ => continue,
                        };
                        self.fns.insert(f.sig.ident.to_string(), v);
                    }
                }
                Item::Type(t) => {
                    self.aliases.insert(t.ident.to_string(), (*t.ty).clone());
                }
                Item::Mod(m) => {
                    if let Some((_, items)) = &m.content {
                        self.items(items);
                    }
                }
                _ => {}
            }
        }
    }
}

/// Every file under `dir` whose name ends in `.ext`, in any folder below it.
fn walk(dir: &Path, ext: &str, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, ext, out);
        } else if p.extension().is_some_and(|x| x == ext) {
            out.push(p);
        }
    }
}

/// The last path segment of a type and its generic arguments.
fn parts(ty: &Type) -> Option<(String, Vec<Type>)> {
    match ty {
        Type::Path(p) => {
            let seg = p.path.segments.last()?;
            let args = match &seg.arguments {
                PathArguments::AngleBracketed(a) => a
                    .args
                    .iter()
                    .filter_map(|g| match g {
                        GenericArgument::Type(t) => Some(t.clone()),
                        _ => None,
                    })
                    .collect(),
                _ => Vec::new(),
            };
            Some((seg.ident.to_string(), args))
        }
        _ => None,
    }
}

impl Source {
    /// A type in TOML's words, and whether it holds numbers.
    fn type_name(&self, ty: &Type) -> (String, bool) {
        if let Type::Array(a) = ty {
            let (inner, num) = self.type_name(&a.elem);
            let n = match &a.len {
                syn::Expr::Lit(l) => match &l.lit {
                    syn::Lit::Int(i) => i.base10_digits().to_string(),
                    _ => "N".into(),
                },
                _ => "N".into(),
            };
            return (format!("array of {n} {inner}s"), num);
        }
        let Some((name, args)) = parts(ty) else {
            return ("value".into(), false);
        };
        if let Some(t) = self.aliases.get(&name) {
            return self.type_name(t);
        }
        match name.as_str() {
            "f64" | "f32" => ("float".into(), true),
            "usize" | "u64" | "u32" | "i64" | "i32" => ("integer".into(), true),
            "bool" => ("bool".into(), false),
            "String" | "PathBuf" => ("string".into(), false),
            "Option" => self.type_name(&args[0]),
            "Vec" => {
                let (inner, num) = self.type_name(&args[0]);
                let inner = if inner.starts_with("array") {
                    inner
                } else {
                    format!("{inner}s")
                };
                (format!("array of {inner}"), num)
            }
            "BTreeMap" | "HashMap" => (format!("table of {}", self.type_name(&args[1]).0), false),
            "Value" => ("any TOML value".into(), false),
            other => match self.decls.get(other) {
                Some(Decl::Enum {
                    tag: None,
                    variants,
                    ..
                }) => {
                    let unit = variants.iter().all(|v| v.fields.is_empty());
                    let names: Vec<String> = variants
                        .iter()
                        .map(|v| {
                            if unit {
                                format!("`\"{}\"`", v.name)
                            } else {
                                format!("`{}`", v.name)
                            }
                        })
                        .collect();
                    if unit {
                        (format!("string: one of {}", names.join(", ")), false)
                    } else {
                        (format!("one-key table: {}", names.join(", ")), false)
                    }
                }
                Some(_) => ("table".into(), false),
                None => (other.to_string(), false),
            },
        }
    }

    /// The declaration a field's type names, through `Option`, `Vec` and `Box`.
    fn decl_of(&self, ty: &Type) -> Option<(&str, &Decl, bool)> {
        let (name, args) = parts(ty)?;
        if let Some(t) = self.aliases.get(&name) {
            return self.decl_of(t);
        }
        match name.as_str() {
            "Option" | "Box" => self.decl_of(&args[0]),
            "Vec" => self.decl_of(&args[0]).map(|(n, d, _)| (n, d, true)),
            _ => self
                .decls
                .get_key_value(&name)
                .map(|(n, d)| (n.as_str(), d, false)),
        }
    }

    /// The value a `#[serde(default)]` field of type `ty` takes.
    fn type_default(&self, ty: &Type) -> String {
        let (name, _) = parts(ty).unwrap_or_default();
        if let Some(Decl::Enum {
            default: Some(d), ..
        }) = self.decls.get(&name)
        {
            return format!("`\"{d}\"`");
        }
        let (shown, _) = self.type_name(ty);
        match shown.as_str() {
            "float" => "`0.0`".into(),
            "integer" => "`0`".into(),
            "bool" => "`false`".into(),
            "table" => "all defaults".into(),
            s if s.starts_with("array") => "`[]`".into(),
            s if s.starts_with("table of") => "`{}`".into(),
            _ => "its type's default".into(),
        }
    }

    fn rows(
        &self,
        path: &str,
        fields: &[FieldDecl],
        variant: Option<&(String, String)>,
        defaults: &Defaults,
        out: &mut Vec<Row>,
    ) {
        let note = variant.map_or(String::new(), |(k, v)| {
            format!("({} = \"{v}\") ", k.rsplit('.').next().unwrap())
        });
        for f in fields {
            let key = match (f.key.is_empty(), path.is_empty()) {
                (true, _) => path.to_string(),
                (false, true) => f.key.clone(),
                (false, false) => format!("{path}.{}", f.key),
            };
            let optional = parts(&f.ty).is_some_and(|(n, _)| n == "Option");
            let doc = format!("{note}{}", f.doc);
            let default = if optional {
                defaults
                    .lookup(&key)
                    .map_or("none".into(), |v| format!("`{}`", inline(v)))
            } else {
                defaults.of(&key, f, self)
            };
            let row = |key: String, ty: String, doc: String, default: String| Row {
                key,
                ty,
                doc,
                default,
                numeric: false,
                probe: false,
                variant: variant.cloned(),
            };
            match self.decl_of(&f.ty) {
                Some((_, Decl::Struct { fields: inner, .. }, many)) => {
                    if f.key.is_empty() {
                        self.rows(&key, inner, variant, defaults, out);
                        continue;
                    }
                    let shown = if many {
                        format!("{key}[]")
                    } else {
                        key.clone()
                    };
                    let ty = if many { "array of tables" } else { "table" };
                    out.push(row(shown.clone(), ty.into(), doc, default));
                    self.rows(&shown, inner, variant, defaults, out);
                }
                Some((
                    _,
                    Decl::Enum {
                        tag: Some(tag),
                        variants,
                        ..
                    },
                    many,
                )) => {
                    let shown = if many {
                        format!("{key}[]")
                    } else {
                        key.clone()
                    };
                    let kinds: Vec<String> = variants
                        .iter()
                        .map(|v| format!("`\"{}\"`", v.name))
                        .collect();
                    let tag_key = format!("{shown}.{tag}");
                    let tag_default = defaults
                        .lookup(&format!("{key}.{tag}"))
                        .map_or("required".into(), |v| format!("required (paper: `{v}`)"));
                    out.push(row(
                        tag_key.clone(),
                        format!("string: one of {}", kinds.join(", ")),
                        format!(
                            "{doc} The `{tag}` key picks one of the forms below: {}.",
                            variants
                                .iter()
                                .map(|v| format!("`{}`, {}", v.name, v.doc.trim_end_matches('.')))
                                .collect::<Vec<_>>()
                                .join("; ")
                        ),
                        if many { "required".into() } else { tag_default },
                    ));
                    for v in variants {
                        let which = (tag_key.clone(), v.name.clone());
                        self.rows(&shown, &v.fields, Some(&which), defaults, out);
                    }
                }
                _ => {
                    let (ty, numeric) = self.type_name(&f.ty);
                    let mut r = row(key.clone(), ty, doc, default);
                    r.numeric = numeric;
                    r.probe = !path.contains("[]");
                    out.push(r);
                }
            }
        }
    }
}

/// The defaults of the paper scenario and of every controller's table.
struct Defaults {
    table: toml::Table,
}

impl Defaults {
    fn new(reg: &Registry) -> Self {
        let mut table = Scenario::paper_text_table().clone();
        let serialized = Scenario::paper().to_table();
        armlab::scenario::load::deep_merge(&mut table, serialized);
        let mut controller = toml::Table::new();
        for spec in reg.all() {
            if let Some(t) = spec.table() {
                controller.insert(
                    t.key().to_string(),
                    toml::Value::Table(t.defaults().clone()),
                );
            }
        }
        let mut over = toml::Table::new();
        over.insert("controller".into(), toml::Value::Table(controller));
        armlab::scenario::load::deep_merge(&mut table, over);
        Defaults { table }
    }

    fn lookup(&self, key: &str) -> Option<&toml::Value> {
        let mut parts = key.split('.');
        let mut v = self.table.get(parts.next()?)?;
        for p in parts {
            v = v.as_table()?.get(p)?;
        }
        Some(v)
    }

    /// The default column: the value a file that leaves the key out gets.
    fn of(&self, key: &str, f: &FieldDecl, src: &Source) -> String {
        let paper = self.lookup(key).map(|v| format!("`{}`", inline(v)));
        if paper.as_deref() == Some("`table`") {
            return if f.default.is_some() {
                "all defaults".into()
            } else {
                "required".into()
            };
        }
        let controller_table = key.starts_with("controller.") && key.matches('.').count() >= 2;
        match (&f.default, paper) {
            (_, Some(p)) if controller_table || key.starts_with("controller.") => p,
            (Some(Some(func)), p) => src
                .fns
                .get(func)
                .map(|v| format!("`{v}`"))
                .or(p)
                .unwrap_or_else(|| format!("computed by `{func}`")),
            (Some(None), Some(p)) => p,
            (Some(None), None) => src.type_default(&f.ty),
            (None, Some(p)) => format!("required (paper: {p})"),
            (None, None) => "required".into(),
        }
    }
}

fn inline(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) if t.is_empty() => "{}".into(),
        toml::Value::Table(_) => "table".into(),
        toml::Value::Array(a) if a.iter().any(|x| x.is_table()) => format!("{} tables", a.len()),
        other => other.to_string(),
    }
}

/// A value of a scenario's table by its dotted path.
fn get<'a>(t: &'a toml::Table, key: &str) -> Option<&'a toml::Value> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    Some(v)
}

/// What the validator says it expected when row `r` is set to each probe value, on the first
/// scenario (the paper, then the shipped files) that sets the key's table (and its variant), or
/// the paper when none does. `None`: no probe reached the key's own check.
fn range(reg: &Registry, bases: &[(String, Scenario, toml::Table)], r: &Row) -> Option<String> {
    let key = &r.key;
    let table = key.rsplit_once('.').map_or("", |(t, _)| t);
    let fits = |t: &toml::Table| {
        let in_table = table.is_empty() || get(t, table).is_some_and(|x| x.is_table());
        let in_variant = r
            .variant
            .as_ref()
            .is_none_or(|(k, v)| get(t, k).and_then(|x| x.as_str()) == Some(v.as_str()));
        in_table && in_variant
    };
    let (name, base, table_of) = bases
        .iter()
        .find(|(_, _, t)| fits(t))
        .or_else(|| r.variant.is_none().then(|| &bases[0]))?;
    let links = base.links();
    let len = get(table_of, key).and_then(|v| v.as_array().map(|a| a.len()));
    let integer = r.ty.contains("integer");
    let array = match r.ty.as_str() {
        "array of floats" | "array of integers" => Some(len.unwrap_or(links).max(1)),
        t if t.starts_with("array") => return None,
        _ => None,
    };
    let probes: &[&str] = if integer {
        &["0", "2", "1000000000"]
    } else {
        &["-1.0", "0.0", "2.0", "1e9"]
    };
    let text = base.to_toml();
    let (mut accepted, mut said) = (0, Vec::<String>::new());
    for p in probes {
        let value = match array {
            Some(n) => format!("[{}]", vec![*p; n].join(",")),
            None => p.to_string(),
        };
        let Err(e) = reg.parse(&text, name, &[format!("{key}={value}")]) else {
            accepted += 1;
            continue;
        };
        let msg = e.to_string();
        let Some(expect) = msg
            .split(&format!("key `{key}"))
            .nth(1)
            .and_then(|rest| rest.split_once("expected ").map(|x| x.1))
        else {
            continue;
        };
        let expect = tidy(expect);
        if !said.contains(&expect) {
            said.push(expect);
        }
    }
    if !said.is_empty() {
        Some(said.join("; "))
    } else if accepted == probes.len() {
        Some("any tried".into())
    } else {
        None
    }
}

/// A validator's expectation without what is particular to the probe: the value it got, the
/// run's size it was set against, a parenthesis that quotes numbers.
fn tidy(expect: &str) -> String {
    let line = expect.lines().next().unwrap_or("");
    let mut e = line.split(", got ").next().unwrap().to_string();
    if let Some(i) = e.find(", but ") {
        e.truncate(i);
    }
    if let Some(i) = e.find(" (")
        && e[i..].contains('=')
    {
        e.truncate(i);
    }
    e.trim().to_string()
}

/// The scenarios probed for ranges: the paper, then every shipped file, by name.
fn bases(reg: &Registry) -> Vec<(String, Scenario, toml::Table)> {
    let mut files = Vec::new();
    walk(&super::root().join("scenarios"), "toml", &mut files);
    files.sort();
    let paper = Scenario::paper();
    let table = paper.to_table();
    let mut out = vec![("paper".to_string(), paper, table)];
    for f in files {
        if let Ok(sc) = reg.load(&f, &[]) {
            let table = sc.to_table();
            out.push((f.display().to_string(), sc, table));
        }
    }
    out
}

/// The unit of a key: the doc's "in UNIT", else its suffix.
fn unit(key: &str, doc: &str) -> String {
    if let Some(rest) = doc.rsplit(", in ").next().filter(|_| doc.contains(", in "))
        && let Some(u) = rest.split(['.', ';', '(']).next()
        && u.len() < 16
        && !u.starts_with(['`', '[', '('])
    {
        return u.trim().to_string();
    }
    let suffixes = [
        ("_nm_per_rad", "N·m/rad"),
        ("_nm2", "N·m²"),
        ("_kgm2", "kg·m²"),
        ("_radps", "rad/s"),
        ("_mps2", "m/s²"),
        ("_nms", "N·m·s/rad"),
        ("_nm", "N·m"),
        ("_rad", "rad"),
        ("_kg", "kg"),
        ("_hz", "Hz"),
        ("_m", "m"),
        ("_s", "s"),
        ("_n", "N"),
    ];
    let last = key.rsplit('.').next().unwrap_or(key);
    suffixes
        .iter()
        .find(|(s, _)| last.ends_with(s))
        .map(|(_, u)| u.to_string())
        .unwrap_or_default()
}

/// The page.
pub fn page() -> String {
    let src = Source::read();
    let reg = Registry::builtin();
    let defaults = Defaults::new(&reg);
    let bases = bases(&reg);
    let mut rows = Vec::new();
    let Some(Decl::Struct { fields, .. }) = src.decls.get("Scenario") else {
        panic!("no `Scenario` serde struct under src/")
    };
    src.rows("", fields, None, &defaults, &mut rows);
    let mut tables: Vec<(String, &Vec<FieldDecl>, &String)> = src
        .decls
        .values()
        .filter_map(|d| match d {
            Decl::Struct { doc, fields } => {
                let path = doc.strip_prefix("`[controller.")?.split(']').next()?;
                (!path.contains('.')).then(|| (format!("controller.{path}"), fields, doc))
            }
            _ => None,
        })
        .collect();
    tables.sort_by(|a, b| a.0.cmp(&b.0));
    for (path, fields, doc) in &tables {
        let d = doc.split_once(": ").map_or(doc.as_str(), |x| x.1);
        rows.push(Row {
            key: path.clone(),
            ty: "table".into(),
            doc: d.to_string(),
            default: "the controller's defaults".into(),
            numeric: false,
            probe: false,
            variant: None,
        });
        src.rows(path, fields, None, &defaults, &mut rows);
    }
    let mut out = super::header(
        "Scenario keys",
        "the serde types of `src/` (from `Scenario` and each `[controller.KEY]` table), the \
         paper scenario, the controllers' default tables and the validator",
    );
    out += "Every key a scenario file may set, by its dotted path (the same path `--set` takes; \
            `[]` marks an array of tables, such as `[[events]]`). *default* is what a file that \
            leaves the key out gets (*required* keys must be set, by the file or its `base`; \
            every built-in controller's table defaults to the paper scenario's). *allowed* is \
            what the validator answers when the key is set to −1, 0, 2 or 10⁹ (integers: 0, 2, \
            10⁹) on the first shipped scenario that sets its table: *any tried* means it \
            accepted them all, *—* that the key was not probed (strings, flags, keys inside \
            arrays of tables). A controller's own table is read only when that controller runs \
            and is merged key by key over its defaults.\n";
    let mut section = String::new();
    for r in rows {
        let top = r.key.split('.').next().unwrap().to_string();
        let top = if top == "controller"
            && r.key.matches('.').count() >= 1
            && r.key != "controller.scheme"
        {
            r.key.split('.').take(2).collect::<Vec<_>>().join(".")
        } else {
            top
        };
        let top = if tables.iter().any(|t| t.0 == top) || !top.starts_with("controller") {
            top
        } else {
            "controller".into()
        };
        let top = if r.key.contains('.') || r.ty.contains("table") {
            top
        } else {
            "top level".into()
        };
        if top != section {
            out += &format!(
                "\n## {}\n\n| key | type | unit | default | allowed | meaning |\n|---|---|---|---|---|---|\n",
                if top == "top level" {
                    top.clone()
                } else {
                    format!("`[{top}]`")
                }
            );
            section = top;
        }
        let allowed = if r.numeric && r.probe {
            range(&reg, &bases, &r).unwrap_or_else(|| "—".into())
        } else {
            "—".into()
        };
        out += &format!(
            "| `{}` | {} | {} | {} | {} | {} |\n",
            r.key,
            super::cell(&r.ty),
            unit(&r.key, &r.doc),
            super::cell(&r.default),
            super::cell(&allowed),
            super::cell(&r.doc)
        );
    }
    out
}
