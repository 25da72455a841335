//! The interactive prompt (rustyline): history in `~/.modpol_history`,
//! multi-line input (an unfinished block continues on the next line), tab
//! completion of registered functions, variables and `:commands`, and
//! `:help [NAME]`, `:load FILE`, `:vars`, `:quit`. An error never ends the
//! session; values print with their type. When stdin is not a terminal the same
//! loop reads plain lines, so the REPL can be driven by a pipe (and tested).

use crate::script::core::Docs;
use crate::Runtime;
use rustyline::completion::{Completer, Pair};
use rustyline::error::ReadlineError;
use rustyline::highlight::Highlighter;
use rustyline::hint::Hinter;
use rustyline::history::DefaultHistory;
use rustyline::validate::Validator;
use rustyline::{Context, Editor, Helper};
use std::io::{BufRead, IsTerminal, Write};
use std::sync::{Arc, Mutex};

const COMMANDS: &[&str] = &[":help", ":load", ":vars", ":quit", ":exit"];

/// Names offered by tab completion; the variables part is refreshed after each entry.
struct Completions {
    functions: Vec<String>,
    variables: Arc<Mutex<Vec<String>>>,
}

impl Helper for Completions {}
impl Hinter for Completions {
    type Hint = String;
}
impl Highlighter for Completions {}
impl Validator for Completions {}

impl Completer for Completions {
    type Candidate = Pair;

    fn complete(
        &self,
        line: &str,
        pos: usize,
        _ctx: &Context<'_>,
    ) -> rustyline::Result<(usize, Vec<Pair>)> {
        let before = &line[..pos];
        let start = before
            .rfind(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
            .map(|i| i + 1)
            .unwrap_or(0);
        let word = &before[start..];
        if word.is_empty() {
            return Ok((start, Vec::new()));
        }
        let vars = self.variables.lock().map(|v| v.clone()).unwrap_or_default();
        let mut out: Vec<String> = COMMANDS
            .iter()
            .map(|c| c.to_string())
            .chain(self.functions.iter().cloned())
            .chain(vars)
            .filter(|n| n.starts_with(word))
            .collect();
        out.sort();
        out.dedup();
        Ok((
            start,
            out.into_iter()
                .map(|n| Pair {
                    display: n.clone(),
                    replacement: n,
                })
                .collect(),
        ))
    }
}

/// True when `src` is an unfinished entry: an open bracket, brace or
/// parenthesis, or an unterminated string, outside comments.
pub fn is_incomplete(src: &str) -> bool {
    let mut depth: i64 = 0;
    let mut chars = src.chars().peekable();
    let mut in_str: Option<char> = None;
    while let Some(c) = chars.next() {
        if let Some(q) = in_str {
            match c {
                '\\' => {
                    chars.next();
                }
                c if c == q => in_str = None,
                _ => {}
            }
            continue;
        }
        match c {
            '"' | '`' => in_str = Some(c),
            '\'' => {
                // A character literal: skip it whole.
                if chars.next() == Some('\\') {
                    chars.next();
                }
                chars.next();
            }
            '/' if chars.peek() == Some(&'/') => {
                for d in chars.by_ref() {
                    if d == '\n' {
                        break;
                    }
                }
            }
            '/' if chars.peek() == Some(&'*') => {
                chars.next();
                let mut prev = ' ';
                for d in chars.by_ref() {
                    if prev == '*' && d == '/' {
                        break;
                    }
                    prev = d;
                }
            }
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            _ => {}
        }
    }
    depth > 0 || in_str.is_some()
}

enum Input {
    Line(String),
    /// A line that is not valid UTF-8 (its 1-based number in the input).
    NotUtf8(usize),
    Interrupted,
    Eof,
}

trait LineSource {
    fn read(&mut self, prompt: &str) -> Input;
    fn remember(&mut self, _entry: &str) {}
}

struct Terminal {
    editor: Editor<Completions, DefaultHistory>,
}

impl LineSource for Terminal {
    fn read(&mut self, prompt: &str) -> Input {
        match self.editor.readline(prompt) {
            Ok(l) => Input::Line(l),
            Err(ReadlineError::Interrupted) => Input::Interrupted,
            Err(_) => Input::Eof,
        }
    }
    fn remember(&mut self, entry: &str) {
        let _ = self.editor.add_history_entry(entry);
    }
}

struct Piped<R: BufRead> {
    input: R,
    line: usize,
}

impl<R: BufRead> Piped<R> {
    fn new(input: R) -> Self {
        Piped { input, line: 0 }
    }
}

impl<R: BufRead> LineSource for Piped<R> {
    fn read(&mut self, _prompt: &str) -> Input {
        // Bytes, not read_line: a line of invalid UTF-8 made read_line fail,
        // and the session ended silently with the rest of the input unread.
        let mut bytes = Vec::new();
        match self.input.read_until(b'\n', &mut bytes) {
            Ok(0) | Err(_) => Input::Eof,
            Ok(_) => {
                self.line += 1;
                match String::from_utf8(bytes) {
                    Ok(s) => Input::Line(s.trim_end_matches(['\n', '\r']).to_string()),
                    Err(_) => Input::NotUtf8(self.line),
                }
            }
        }
    }
}

/// The `import "path" as alias` statements of an entry, in order.
fn imports_in(src: &str) -> Vec<(String, String)> {
    let mut found = Vec::new();
    let mut rest = src;
    while let Some(i) = rest.find("import") {
        let before_ok = rest[..i]
            .chars()
            .next_back()
            .is_none_or(|c| !(c.is_alphanumeric() || c == '_'));
        let after = &rest[i + "import".len()..];
        rest = after;
        if !before_ok {
            continue;
        }
        let after = after.trim_start();
        let Some(quoted) = after.strip_prefix('"') else {
            continue;
        };
        let Some(end) = quoted.find('"') else {
            continue;
        };
        let path = &quoted[..end];
        let tail = quoted[end + 1..].trim_start();
        let Some(tail) = tail.strip_prefix("as") else {
            continue;
        };
        let alias: String = tail
            .trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !alias.is_empty() {
            found.push((path.to_string(), alias));
        }
    }
    found
}

fn history_path() -> Option<std::path::PathBuf> {
    dirs::home_dir().map(|h| h.join(".modpol_history"))
}

/// Run the REPL on the terminal, or on piped stdin when it is not one.
pub fn run(rt: &mut Runtime) -> std::io::Result<()> {
    let stdout = std::io::stdout();
    if std::io::stdin().is_terminal() {
        let variables = Arc::new(Mutex::new(Vec::new()));
        let mut functions: Vec<String> =
            rt.docs().entries().iter().map(|e| e.name.clone()).collect();
        functions.retain(|n| n.chars().all(|c| c.is_alphanumeric() || c == '_'));
        functions.sort();
        functions.dedup();
        let mut editor: Editor<Completions, DefaultHistory> =
            Editor::new().map_err(|e| std::io::Error::other(e.to_string()))?;
        editor.set_helper(Some(Completions {
            functions,
            variables: variables.clone(),
        }));
        if let Some(p) = history_path() {
            let _ = editor.load_history(&p);
        }
        println!("{}", greeting());
        let mut term = Terminal { editor };
        let r = session(
            rt,
            &mut term,
            &mut stdout.lock(),
            &mut std::io::stderr(),
            Some(&variables),
        );
        if let Some(p) = history_path() {
            let _ = term.editor.save_history(&p);
        }
        r
    } else {
        let stdin = std::io::stdin();
        let mut src = Piped::new(stdin.lock());
        session(
            rt,
            &mut src,
            &mut stdout.lock(),
            &mut std::io::stderr(),
            None,
        )
    }
}

/// Run a REPL session over any line reader, writing values to `out` and
/// errors to `errors` (used by tests).
pub fn run_with(
    rt: &mut Runtime,
    input: impl BufRead,
    out: &mut impl Write,
    errors: &mut impl Write,
) -> std::io::Result<()> {
    session(rt, &mut Piped::new(input), out, errors, None)
}

fn session(
    rt: &mut Runtime,
    src: &mut impl LineSource,
    out: &mut impl Write,
    errors: &mut impl Write,
    variables: Option<&Arc<Mutex<Vec<String>>>>,
) -> std::io::Result<()> {
    let mut entry = 1usize;
    loop {
        let mut buf = String::new();
        let mut prompt = "modpol> ";
        let text = loop {
            match src.read(prompt) {
                Input::Eof => {
                    if buf.is_empty() {
                        return Ok(());
                    }
                    break buf;
                }
                Input::Interrupted => {
                    buf.clear();
                    prompt = "modpol> ";
                    continue;
                }
                Input::NotUtf8(n) => {
                    writeln!(
                        errors,
                        "error: input line {n} is not valid UTF-8; it was skipped"
                    )?;
                    errors.flush()?;
                    continue;
                }
                Input::Line(l) => {
                    if !buf.is_empty() {
                        buf.push('\n');
                    }
                    buf.push_str(&l);
                    if is_incomplete(&buf) {
                        prompt = "   ...> ";
                        continue;
                    }
                    break buf;
                }
            }
        };
        let trimmed = text.trim();
        if trimmed.is_empty() {
            continue;
        }
        src.remember(trimmed);
        if let Some(cmd) = trimmed.strip_prefix(':') {
            let mut parts = cmd.splitn(2, char::is_whitespace);
            let name = parts.next().unwrap_or("");
            let arg = parts.next().map(str::trim).filter(|a| !a.is_empty());
            match name {
                "quit" | "exit" | "q" => return Ok(()),
                "help" | "h" => writeln!(out, "{}", help_text(rt, arg))?,
                "vars" => {
                    for (n, _, v) in rt.scope().iter() {
                        writeln!(out, "{n}: {}", rt.type_name(&v))?;
                    }
                }
                "load" => match arg {
                    None => writeln!(errors, "error: :load needs a file name")?,
                    Some(f) => match rt.run_file(std::path::Path::new(f)) {
                        Ok(v) => print_value(rt, &v, out)?,
                        Err(e) => writeln!(errors, "{e}")?,
                    },
                },
                other => writeln!(
                    errors,
                    "error: unknown command :{other}; commands are {}",
                    COMMANDS.join(", ")
                )?,
            }
        } else {
            // A Ctrl-C during an earlier entry stopped that entry only.
            crate::host::clear_interrupt();
            match rt.run_source(&text, &format!("<repl:{entry}>")) {
                Ok(v) => {
                    // Rhai drops a script's imports when it ends; the session
                    // keeps them for the entries that follow.
                    for (path, alias) in imports_in(&text) {
                        if let Err(e) = rt.keep_import(&path, &alias) {
                            writeln!(errors, "{e}")?;
                        }
                    }
                    print_value(rt, &v, out)?
                }
                Err(e) => writeln!(errors, "{e}")?,
            }
            entry += 1;
        }
        out.flush()?;
        errors.flush()?;
        if let Some(vars) = variables {
            if let Ok(mut v) = vars.lock() {
                *v = rt.scope().iter().map(|(n, _, _)| n.to_string()).collect();
            }
        }
    }
}

fn print_value(rt: &Runtime, v: &rhai::Dynamic, out: &mut impl Write) -> std::io::Result<()> {
    if v.is_unit() {
        return Ok(());
    }
    writeln!(out, "{} : {}", rt.display(v), rt.type_name(v))
}

/// The REPL's one-line greeting (on a terminal).
pub fn greeting() -> String {
    format!(
        "modpol {} — type Rhai; :help shows the domains and an example of each, \
         :load FILE runs a script here, :quit leaves",
        env!("CARGO_PKG_VERSION")
    )
}

/// The first steps `:help` shows: a three-line example per area, each one
/// runnable as it stands (tests/repl.rs runs them).
pub const GUIDE: &[(&str, &str)] = &[
    (
        "values (Vectors, Matrices, numbers)",
        "let v = vec([1, 2, 3]);\n\
         let m = diag([2.0, 1.0, 0.5]);\n\
         fmt(m.solve(v), 4)",
    ),
    (
        "movement primitives (DMPs, ProMPs)",
        "let t = linspace(0, 1, 101).to_array();\n\
         let d = dmp_fit(trajectory(t, t.map(|x| [x * x * (3.0 - 2.0 * x)])), #{ basis: 10 });\n\
         d.rollout(#{ goal: [2.0] }).at(1.0)",
    ),
    (
        "policy search (policies, learners, learning curves)",
        "let task = sphere(#{ dim: 3, seed: 1 });\n\
         let run = learn(task, linear_gaussian(#{ mean: zeros(3), std: 0.5 }), reps(), #{ iterations: 10 });\n\
         fmt(run.curve.mean, 3)",
    ),
    (
        "tasks (simulated robots)",
        "let t = hockey_target();\n\
         let o = t.rollout([2.0, 0.75, 0.5], t.demo_theta());\n\
         fmt(o.reward, 4)",
    ),
];

fn help_text(rt: &Runtime, name: Option<&str>) -> String {
    match name {
        None => {
            let mut s = String::from(
                "Type Rhai statements; an unfinished block continues on the next line.\n\
                 Commands: :help [NAME | DOMAIN | all]  :load FILE  :vars  :quit\n\n\
                 Domains (:help DOMAIN lists its functions, :help all every one):\n",
            );
            for (d, n) in rt.docs().domains() {
                s.push_str(&format!("  {d} ({n})\n"));
            }
            for (area, code) in GUIDE {
                s.push_str(&format!("\nFirst steps with {area}:\n"));
                for line in code.lines() {
                    s.push_str(&format!("  {line}\n"));
                }
            }
            s
        }
        Some("all") => Docs::render(&rt.docs().matching(None)),
        Some(n) => {
            let exact = rt.docs().lookup(n);
            let domain = rt.docs().domain(n);
            let entries = if !exact.is_empty() {
                exact
            } else if !domain.is_empty() {
                domain
            } else {
                rt.docs().matching(Some(n))
            };
            if entries.is_empty() {
                format!("no function matches \"{n}\"")
            } else {
                Docs::render(&entries)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incomplete_detection() {
        assert!(is_incomplete("fn f(x) {"));
        assert!(is_incomplete("let a = [1,\n2"));
        assert!(!is_incomplete("fn f(x) { x + 1 }"));
        assert!(!is_incomplete("let s = \"{\";"));
        assert!(!is_incomplete("// {\n1"));
        assert!(is_incomplete("let s = \"abc"));
    }
}
