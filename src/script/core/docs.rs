//! The documentation of every registered function: what `modpol doc` prints
//! and the REPL's `:help` shows.

/// One registered function's documentation.
#[derive(Clone, Debug)]
pub struct DocEntry {
    /// The domain it belongs to ("linear algebra", "ProMP", ...).
    pub domain: String,
    /// The function's name as scripts call it.
    pub name: String,
    /// How it is called, e.g. `promp_fit(demos, #{ basis, ridge }) -> ProMP`.
    pub signature: String,
    /// One line of help.
    pub help: String,
    /// The options map the function takes, when it is declared as a table
    /// (the scene options of the simulated tasks): one line per key.
    pub options: Vec<OptionDoc>,
}

/// One key of a function's options map, as `modpol doc` lists it.
#[derive(Clone, Debug, PartialEq)]
pub struct OptionDoc {
    /// The key, as scripts write it (`friction`).
    pub key: String,
    /// Its default as a script literal (`0.05`, `[2.3, 2.7, 3.1]`).
    pub default: String,
    /// One line saying what it is, with its unit.
    pub doc: String,
}

/// The documentation of every registered function, in registration order.
#[derive(Clone, Debug, Default)]
pub struct Docs {
    pub(super) entries: Vec<DocEntry>,
}

impl Docs {
    /// All entries.
    pub fn entries(&self) -> &[DocEntry] {
        &self.entries
    }

    /// The entries whose name, domain or help contains `filter` (case-insensitive).
    pub fn matching(&self, filter: Option<&str>) -> Vec<&DocEntry> {
        let f = filter.map(|f| f.to_lowercase());
        self.entries
            .iter()
            .filter(|e| match &f {
                None => true,
                Some(f) => {
                    e.name.to_lowercase().contains(f)
                        || e.domain.to_lowercase().contains(f)
                        || e.help.to_lowercase().contains(f)
                }
            })
            .collect()
    }

    /// The domains in registration order, each with its number of entries.
    pub fn domains(&self) -> Vec<(String, usize)> {
        let mut out: Vec<(String, usize)> = Vec::new();
        for e in &self.entries {
            match out.iter_mut().find(|(d, _)| *d == e.domain) {
                Some((_, n)) => *n += 1,
                None => out.push((e.domain.clone(), 1)),
            }
        }
        out
    }

    /// The entries of the domain named `domain` (case-insensitive).
    pub fn domain(&self, domain: &str) -> Vec<&DocEntry> {
        self.entries
            .iter()
            .filter(|e| e.domain.eq_ignore_ascii_case(domain))
            .collect()
    }

    /// The entries for exactly `name`.
    pub fn lookup(&self, name: &str) -> Vec<&DocEntry> {
        self.entries.iter().filter(|e| e.name == name).collect()
    }

    /// Text grouped by domain, as `modpol doc` prints it.
    pub fn render(entries: &[&DocEntry]) -> String {
        let mut groups: Vec<(&str, Vec<&DocEntry>)> = Vec::new();
        for e in entries {
            match groups.iter_mut().find(|(d, _)| *d == e.domain) {
                Some((_, v)) => v.push(e),
                None => groups.push((&e.domain, vec![e])),
            }
        }
        let mut out = String::new();
        for (domain, es) in groups {
            out.push_str(&format!("## {domain}\n"));
            let width = es
                .iter()
                .map(|e| e.signature.len())
                .max()
                .unwrap_or(0)
                .min(60);
            for e in es {
                if e.signature.len() > width {
                    out.push_str(&format!(
                        "  {}\n  {:width$}    {}\n",
                        e.signature, "", e.help
                    ));
                } else {
                    out.push_str(&format!("  {:width$}    {}\n", e.signature, e.help));
                }
                let key_width = e
                    .options
                    .iter()
                    .map(|o| o.key.len() + o.default.len() + 2)
                    .max()
                    .unwrap_or(0);
                for o in &e.options {
                    let kv = format!("{}: {}", o.key, o.default);
                    out.push_str(&format!("      {kv:key_width$}    {}\n", o.doc));
                }
            }
            out.push('\n');
        }
        out
    }
}
