//! `modpol check`'s second pass: calls to functions that do not exist.
//!
//! Rhai resolves a call only when it runs, so a misspelt function name in the
//! last line of a two-hour experiment fails after two hours. Once a script
//! compiles, its AST is walked and every plain call and method call is looked
//! up by name among the functions the engine has (modpol's and Rhai's
//! packages), the script's own functions and Rhai's keywords.
//!
//! A plain call `f(x)` reaches nothing else: Rhai does not call a function
//! pointer held in a variable that way (it needs `f.call(x)`), so that case is
//! reported with that hint. A method call `m.f(x)` may also call a function
//! pointer stored in a map, so names that can be a map's key (a key in a map
//! literal, a property, a string) are let through, and so are calls into
//! imported modules (`m::f`). What is reported cannot resolve, unless the
//! script makes the name at run time (a map key computed as a string, a
//! function defined inside `eval`).

use super::{pos_text, ErrorKind, ScriptError};
use rhai::{ASTNode, Engine, Expr, Position, Scope, Stmt, AST};
use std::collections::BTreeSet;

/// Functions that Rhai's evaluator handles itself and that are not in any
/// package's signatures.
const KEYWORDS: &[&str] = &[
    "print",
    "debug",
    "type_of",
    "eval",
    "Fn",
    "call",
    "curry",
    "is_shared",
    "is_def_fn",
    "is_def_var",
];

/// Every call in `ast` to a name that no function or keyword has (nor, for a
/// method call, a possible map key), one error each, in source order.
pub(super) fn unknown_calls(
    engine: &Engine,
    scope: &Scope,
    ast: &AST,
    file: &str,
) -> Vec<ScriptError> {
    let mut known: BTreeSet<String> = engine
        .gen_fn_signatures(true)
        .iter()
        .filter_map(|s| s.split('(').next())
        .map(str::to_string)
        .collect();
    known.extend(KEYWORDS.iter().map(|k| k.to_string()));
    // Names a variable can have (for the hint), and names a map's key can
    // have (a method call may call a function pointer stored under one).
    let mut variables: BTreeSet<String> = scope.iter().map(|(n, ..)| n.to_string()).collect();
    let mut keys: BTreeSet<String> = BTreeSet::new();
    for f in ast.iter_functions() {
        known.insert(f.name.to_string());
        variables.extend(f.params.iter().map(|p| p.to_string()));
    }
    let mut calls: Vec<(String, Position, bool)> = Vec::new();
    ast.walk(&mut |path: &[ASTNode]| {
        match path.last() {
            // Operators and calls into imported modules (`m::f`) are skipped.
            Some(ASTNode::Expr(Expr::FnCall(call, pos)))
            | Some(ASTNode::Stmt(Stmt::FnCall(call, pos)))
                if !call.is_operator_call() && !call.is_qualified() =>
            {
                calls.push((call.name.to_string(), *pos, false));
            }
            Some(ASTNode::Expr(Expr::MethodCall(call, pos))) => {
                calls.push((call.name.to_string(), *pos, true));
            }
            Some(ASTNode::Expr(Expr::Variable(v, ..))) => {
                variables.insert(v.1.to_string());
            }
            Some(ASTNode::Stmt(Stmt::Var(v, ..))) => {
                variables.insert(v.0.name.to_string());
            }
            Some(ASTNode::Stmt(Stmt::For(f, ..))) => {
                variables.insert(f.0.name.to_string());
                if let Some(counter) = &f.1 {
                    variables.insert(counter.name.to_string());
                }
            }
            Some(ASTNode::Expr(Expr::Property(p, ..))) => {
                keys.insert(p.2.to_string());
            }
            Some(ASTNode::Expr(Expr::Map(m, ..))) => {
                keys.extend(m.0.iter().map(|(key, _)| key.name.to_string()));
            }
            // A map literal whose values are all constants is folded into one.
            Some(ASTNode::Expr(Expr::DynamicConstant(d, _))) => {
                if let Some(m) = d.read_lock::<rhai::Map>() {
                    keys.extend(m.keys().map(|k| k.to_string()));
                }
            }
            // `m["f"] = |x| …` stores a method under a string.
            Some(ASTNode::Expr(Expr::StringConstant(s, _))) => {
                keys.insert(s.to_string());
            }
            _ => {}
        }
        true
    });
    calls.sort_by_key(|(_, pos, _)| (pos.line(), pos.position()));
    calls
        .into_iter()
        .filter(|(name, _, method)| !(known.contains(name) || *method && keys.contains(name)))
        .map(|(name, pos, method)| {
            let what = if method { "method" } else { "function" };
            let hint = if !method && variables.contains(&name) {
                format!("; `{name}` is a variable, and a function it holds is called with `{name}.call(…)`")
            } else {
                closest(&name, &known)
                    .map(|c| format!("; did you mean `{c}`?"))
                    .unwrap_or_default()
            };
            ScriptError {
                kind: ErrorKind::Compile,
                message: format!(
                    "{}: unknown {what} `{name}`: no modpol, Rhai or script function has this name{hint} (`modpol doc` lists them)",
                    pos_text(file, pos)
                ),
                line: pos.line(),
            }
        })
        .collect()
}

/// The known name nearest to `name` by edit distance, if it is close enough
/// to be the intended one (at most a third of the letters differ).
fn closest<'a>(name: &str, known: &'a BTreeSet<String>) -> Option<&'a str> {
    known
        .iter()
        .filter(|k| {
            k.chars()
                .next()
                .is_some_and(|c| c.is_alphabetic() || c == '_')
        })
        .map(|k| (strsim::levenshtein(name, k), k))
        .filter(|(d, _)| *d > 0 && *d * 3 <= name.chars().count().max(3))
        .min()
        .map(|(_, k)| k.as_str())
}
