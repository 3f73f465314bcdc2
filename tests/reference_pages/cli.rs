//! `cli.md`: every command and flag, walked from clap's description of the command line.

use clap::{Arg, ArgAction, Command, CommandFactory};

/// The page.
pub fn page() -> String {
    let mut cmd = armlab::cli::Cli::command();
    cmd.build();
    let mut out = super::header("Command line", "clap's description of `armlab::cli::Cli`");
    out += &format!(
        "{}\n\nEvery command, with its arguments in the order `armlab help COMMAND` shows them. \
         Exit codes: 0 on success, 2 for bad input (nothing is written), 1 for a failed run, \
         128 + n after signal n (logs finalised), 141 when standard output is closed; \
         [Failure behaviour](../failures.md) says what armlab does on every kind of fault.\n\n",
        cmd.get_about().map(|s| s.to_string()).unwrap_or_default()
    );
    out += "| command | what it does |\n|---|---|\n";
    for sub in visible(&cmd) {
        out += &format!(
            "| [`armlab {}`](#armlab-{}) | {} |\n",
            sub.get_name(),
            sub.get_name(),
            super::cell(&about(sub))
        );
    }
    for sub in visible(&cmd) {
        out += &command(sub, "armlab");
    }
    out
}

fn visible(cmd: &Command) -> impl Iterator<Item = &Command> {
    cmd.get_subcommands()
        .filter(|s| !s.is_hide_set() && s.get_name() != "help")
}

fn about(c: &Command) -> String {
    c.get_about().map(|s| s.to_string()).unwrap_or_default()
}

fn command(c: &Command, parent: &str) -> String {
    let name = format!("{parent} {}", c.get_name());
    let mut out = format!("\n## `{name}`\n\n");
    let long = c.get_long_about().map(|s| s.to_string());
    out += &format!("{}\n\n", long.unwrap_or_else(|| about(c)));
    let usage = c.clone().render_usage().to_string();
    let usage = usage.trim_start_matches("Usage: ");
    // clap names a built subcommand by its whole path already ("armlab run [OPTIONS]").
    let usage = if usage.starts_with(&name) {
        usage.to_string()
    } else {
        usage.replacen(c.get_name(), &name, 1)
    };
    out += &format!("```text\n{usage}\n```\n\n");
    let args: Vec<&Arg> = c
        .get_arguments()
        .filter(|a| !a.is_hide_set() && !matches!(a.get_id().as_str(), "help" | "version"))
        .collect();
    if !args.is_empty() {
        out += "| argument | default | meaning |\n|---|---|---|\n";
        for a in args {
            out += &format!(
                "| {} | {} | {} |\n",
                spelling(a),
                super::cell(&default(a)),
                super::cell(&help(a))
            );
        }
    }
    for sub in visible(c) {
        out += &command(sub, &name);
    }
    out
}

/// `--flag <VALUE>`, `-s, --flag`, or `<POSITIONAL>`.
fn spelling(a: &Arg) -> String {
    let value = a
        .get_value_names()
        .map(|v| {
            v.iter()
                .map(|n| format!("<{n}>"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_else(|| format!("<{}>", a.get_id().as_str().to_uppercase()));
    let takes = !matches!(
        a.get_action(),
        ArgAction::SetTrue | ArgAction::SetFalse | ArgAction::Count
    );
    let optional_value = a.get_num_args().is_some_and(|n| n.min_values() == 0);
    let value = if optional_value {
        format!("[{value}]")
    } else {
        value
    };
    let repeat = if matches!(a.get_action(), ArgAction::Append) {
        "…"
    } else {
        ""
    };
    match (a.get_short(), a.get_long()) {
        (None, None) => format!("`{value}`{repeat}"),
        (s, l) => {
            let mut names = Vec::new();
            if let Some(s) = s {
                names.push(format!("-{s}"));
            }
            if let Some(l) = l {
                names.push(format!("--{l}"));
            }
            let aliases = a
                .get_visible_aliases()
                .map(|v| v.iter().map(|x| format!("--{x}")).collect::<Vec<_>>())
                .unwrap_or_default();
            names.extend(aliases);
            let v = if takes {
                format!(" {value}")
            } else {
                String::new()
            };
            format!("`{}{v}`{repeat}", names.join(", "))
        }
    }
}

fn default(a: &Arg) -> String {
    let d: Vec<String> = a
        .get_default_values()
        .iter()
        .map(|v| v.to_string_lossy().into_owned())
        .collect();
    if matches!(a.get_action(), ArgAction::SetTrue) {
        "off".into()
    } else if d.is_empty() {
        if a.is_required_set() {
            "required".into()
        } else {
            "—".into()
        }
    } else {
        format!("`{}`", d.join(","))
    }
}

fn help(a: &Arg) -> String {
    let text = a
        .get_long_help()
        .or(a.get_help())
        .map(|s| s.to_string())
        .unwrap_or_default();
    let values: Vec<String> = a
        .get_possible_values()
        .iter()
        .filter(|v| !v.is_hide_set())
        .map(|v| format!("`{}`", v.get_name()))
        .collect();
    if values.is_empty() || matches!(a.get_action(), ArgAction::SetTrue) {
        text
    } else {
        format!("{text} (one of {})", values.join(", "))
    }
}
