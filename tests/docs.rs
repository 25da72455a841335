//! `modpol doc` cannot fall behind the engine: every name a script can call
//! that modpol registers (functions and methods, property getters and
//! setters, indexers, operators, `to_string`/`to_debug`) has a doc entry, and
//! every doc entry names something registered.
//!
//! The engine side is Rhai's own list of the functions in the engine's global
//! namespace (`Engine::gen_fn_signatures(false)`: what modpol registered, not
//! Rhai's standard packages). Rhai names a getter `get$x`, a setter `set$x`
//! and the indexer `index$get$`/`index$set$`. The docs side is `Runtime::docs()`:
//! an entry's `name` lists one or more names separated by spaces (one entry may
//! cover `+ -`, or the properties `label x mean`), and its signature tells a
//! property (`c.mean`, no parentheses) from a method (`p.mean(t)`), and `[]`
//! stands for the indexer. The check is by name (one entry documents all the
//! overloads of its name), except for `to_string`/`to_debug`, which every
//! printable type has: those are checked per receiver type.

use modpol::Runtime;
use std::collections::BTreeSet;

/// Names still registered outside `Registrar` (so without a doc entry) in
/// src/script/learn.rs, src/script/learn/tasks.rs and src/script/tasks.rs,
/// which are being converted. Empty this list as they are; the test fails on
/// an entry here that has become documented, so the list cannot go stale.
const NOT_YET_DOCUMENTED: &[&str] = &[];

/// The engine's names for what a doc entry documents.
fn documented_names(name: &str, signature: &str) -> Vec<String> {
    let mut out = Vec::new();
    for n in name.split_whitespace() {
        if n == "[]" {
            out.push("index$get$".to_string());
            out.push("index$set$".to_string());
        } else if !n.chars().all(|c| c.is_alphanumeric() || c == '_') {
            out.push(n.to_string()); // an operator
        } else {
            let called = signature.contains(&format!("{n}("));
            let property = signature.match_indices(&format!(".{n}")).any(|(i, m)| {
                let next = signature[i + m.len()..].chars().next();
                !matches!(next, Some(c) if c == '(' || c.is_alphanumeric() || c == '_')
            });
            if called {
                out.push(n.to_string());
            }
            if property {
                out.push(format!("get${n}"));
                out.push(format!("set${n}"));
            }
            if !called && !property {
                // Neither shape: the entry is wrong, report it as is.
                out.push(format!("?{n}"));
            }
        }
    }
    out
}

/// The type of the first parameter in the rest of an engine signature
/// (`v: &mut Vector) -> String` gives `Vector`).
fn receiver_type(rest: &str) -> String {
    let first = rest.split([',', ')']).next().unwrap_or("");
    let ty = first.split_once(':').map(|(_, t)| t).unwrap_or(first);
    ty.trim().trim_start_matches("&mut ").trim().to_string()
}

#[test]
fn every_registered_name_is_documented_and_every_doc_names_a_registration() {
    let rt = Runtime::new();
    let registered: BTreeSet<String> = rt
        .engine()
        .gen_fn_signatures(false)
        .iter()
        .filter_map(|s| s.split('(').next())
        .map(|n| n.trim().to_string())
        .collect();
    assert!(
        registered.len() > 100 && registered.contains("vec"),
        "the engine's list does not look like modpol's: {registered:?}"
    );

    let mut documented: BTreeSet<String> = BTreeSet::new();
    let mut registered_by_type: BTreeSet<String> = BTreeSet::new();
    let mut dangling: Vec<String> = Vec::new();
    for e in rt.docs().entries() {
        for n in documented_names(&e.name, &e.signature) {
            // A property entry covers a setter only where one exists.
            if n.starts_with("set$") && !registered.contains(&n) {
                continue;
            }
            if !registered.contains(&n) {
                dangling.push(format!("{n}  (entry \"{}\": {})", e.name, e.signature));
            }
            documented.insert(n);
        }
    }
    // Every type's `to_string`/`to_debug` pair, by receiver type: the engine's
    // signature names it (`to_string(v: &mut Vector) -> String`), a display
    // entry's signature starts with it (`Vector: v.to_string(), ...`).
    let shown: BTreeSet<String> = rt
        .docs()
        .entries()
        .iter()
        .filter(|e| e.name == "to_string to_debug")
        .filter_map(|e| e.signature.split(':').next())
        .map(|t| t.trim().to_string())
        .collect();
    for sig in rt.engine().gen_fn_signatures(false) {
        for f in ["to_string", "to_debug"] {
            if let Some(rest) = sig.strip_prefix(&format!("{f}(")) {
                let ty = receiver_type(rest);
                if shown.contains(&ty) {
                    documented.insert(format!("{f}({ty})"));
                }
                registered_by_type.insert(format!("{f}({ty})"));
            }
        }
    }
    let allowed: BTreeSet<String> = NOT_YET_DOCUMENTED.iter().map(|s| s.to_string()).collect();
    let undocumented: Vec<&String> = registered
        .iter()
        .chain(registered_by_type.iter())
        .filter(|n| !documented.contains(*n) && !allowed.contains(*n))
        .collect();
    let stale: Vec<&String> = allowed
        .iter()
        .filter(|n| {
            documented.contains(*n) || !(registered.contains(*n) || registered_by_type.contains(*n))
        })
        .collect();
    assert!(
        undocumented.is_empty() && dangling.is_empty() && stale.is_empty(),
        "registered without a doc entry (use Registrar: func, getter, property, \
         getters, indexer, overload + doc, display):\n  {}\n\
         doc entries naming nothing registered:\n  {}\n\
         allow-listed names that are now documented or gone (remove them from \
         NOT_YET_DOCUMENTED):\n  {}",
        undocumented
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n  "),
        dangling.join("\n  "),
        stale
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n  "),
    );
}

#[test]
fn the_name_reading_tells_properties_from_methods() {
    assert_eq!(documented_names("mean", "p.mean(t) -> Vector"), ["mean"]);
    assert_eq!(
        documented_names("label x", "c.label, c.x"),
        ["get$label", "set$label", "get$x", "set$x"]
    );
    assert_eq!(documented_names("+ -", "a + b, a - b"), ["+", "-"]);
    assert_eq!(documented_names("[]", "v[i]"), ["index$get$", "index$set$"]);
    assert_eq!(documented_names("vec", "v.vector -> x"), ["?vec"]);
    assert_eq!(
        documented_names("to_string to_debug", "v.to_string(), v.to_debug()"),
        ["to_string", "to_debug"]
    );
}
