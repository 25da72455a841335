//! What the fuzzer calls: every documented form of the script surface, read
//! from the runtime's registry (`Runtime::docs()`), and the Rhai snippets that
//! build a valid (or deliberately broken) value of every script type.
//!
//! Nothing here lists functions by hand: a function registered and documented
//! tomorrow is parsed from its signature and called. What is listed by hand is
//! how to *build* a value of each type and which values a parameter name
//! usually takes; a type or parameter name this table does not know falls back
//! to every known type and to the edge-value pool, so it is still exercised.

use modpol::Runtime;

/// One way a documented entry is called, parsed from its signature.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// `name(params)` or `recv.name(params)`.
    Call {
        /// The receiver, for a method.
        recv: Option<Operand>,
        /// The function name as scripts write it.
        name: String,
        /// The parameters as the signature names them.
        params: Vec<Param>,
    },
    /// `recv.name`: a property read.
    Prop {
        /// The value the property is read from.
        recv: Operand,
        /// The property name.
        name: String,
    },
    /// `lhs OP rhs`.
    Binary {
        /// Left operand.
        lhs: Operand,
        /// The operator (`+`, `-`, `*`, `/`, `==`, `!=`).
        op: String,
        /// Right operand.
        rhs: Operand,
    },
    /// `-x`.
    Neg(Operand),
    /// `v[i]` (read) or `v[i] = x` (write).
    Index {
        /// The indexed value.
        recv: Operand,
        /// Whether the form writes.
        set: bool,
    },
}

/// An operand: a named value (a receiver letter such as `p`, resolved to
/// candidate types) or a number literal written in the signature (`1.0 - s`).
#[derive(Clone, Debug, PartialEq)]
pub enum Operand {
    /// A name, with the script types it may stand for.
    Named {
        /// The name in the signature (`p`, `ctrl`, `M`).
        letter: String,
        /// Candidate script types, most likely first.
        types: Vec<String>,
    },
    /// A literal from the signature, used as written.
    Literal(String),
}

/// One parameter of a call.
#[derive(Clone, Debug, PartialEq)]
pub enum Param {
    /// A plain parameter (`t`, `path`, `theta`).
    Plain(String),
    /// An options map with the keys the signature (or the entry's option
    /// table) names, each with a default literal when the table gives one.
    Options(Vec<(String, Option<String>)>),
    /// An array of the listed items (`[p, q, ...]`, `[a1, a2, ...]`).
    List(Vec<String>),
}

/// A form with the documentation entry it came from.
#[derive(Clone, Debug)]
pub struct Form {
    /// Index into the runtime's doc entries.
    pub entry: usize,
    /// The entry's function name.
    pub name: String,
    /// The entry's domain.
    pub domain: String,
    /// The parsed shape.
    pub shape: Shape,
}

/// Every documented form of the runtime, and the signatures that could not be
/// parsed (reported, so that a new kind of signature gets noticed).
pub fn forms(rt: &Runtime) -> (Vec<Form>, Vec<String>) {
    let mut out = Vec::new();
    let mut unparsed = Vec::new();
    for (i, e) in rt.docs().entries().iter().enumerate() {
        let options: Vec<(String, Option<String>)> = e
            .options
            .iter()
            .map(|o| (o.key.clone(), Some(o.default.clone())))
            .collect();
        let shapes = parse_signature(&e.signature, &options);
        if shapes.is_empty() {
            unparsed.push(format!("{} [{}]: {}", e.name, e.domain, e.signature));
        }
        for shape in shapes {
            out.push(Form {
                entry: i,
                name: e.name.clone(),
                domain: e.domain.clone(),
                shape,
            });
        }
    }
    (out, unparsed)
}

/// Split `s` at the top-level occurrences of `sep` (outside brackets, braces,
/// parentheses and string quotes).
pub fn split_top(s: &str, sep: char) -> Vec<String> {
    let mut out = Vec::new();
    let mut depth = 0i32;
    let mut quoted = false;
    let mut cur = String::new();
    for ch in s.chars() {
        match ch {
            '"' => quoted = !quoted,
            '(' | '[' | '{' if !quoted => depth += 1,
            ')' | ']' | '}' if !quoted => depth -= 1,
            _ => {}
        }
        if ch == sep && depth == 0 && !quoted {
            out.push(cur.trim().to_string());
            cur.clear();
        } else {
            cur.push(ch);
        }
    }
    if !cur.trim().is_empty() {
        out.push(cur.trim().to_string());
    }
    out
}

fn is_ident(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn is_number(s: &str) -> bool {
    s.parse::<f64>().is_ok()
}

/// Parse a signature such as `p.condition(t, y, sigma) -> ProMP`,
/// `a + b, a - b`, `c.label, c.x` or `Vector: v.to_string(), v.to_debug()`
/// into the shapes it documents. `options` is the entry's option table
/// (used for a `#{ options }` placeholder).
pub fn parse_signature(sig: &str, options: &[(String, Option<String>)]) -> Vec<Shape> {
    // The return type is irrelevant to calling; a trailing `  (Type)`
    // annotation pins the receiver's type (methods shared by policy kinds).
    let mut s = sig.to_string();
    if let Some(i) = top_level_find(&s, " -> ") {
        s.truncate(i);
    }
    let mut pinned: Option<String> = None;
    if let Some(i) = sig.rfind("  (") {
        let tail = sig[i + 3..].trim_end_matches(')').trim();
        if is_ident(tail) {
            pinned = Some(tail.to_string());
        }
    }
    let mut body = s.trim().to_string();
    // `Type: v.to_string(), ...`: the receivers are of that type.
    if let Some((head, rest)) = body.split_once(": ") {
        if is_ident(head.trim()) && head.trim().chars().next().is_some_and(|c| c.is_uppercase()) {
            pinned = Some(head.trim().to_string());
            body = rest.to_string();
        }
    }
    let mut out = Vec::new();
    for item in split_top(&body, ',') {
        if let Some(shape) = parse_item(&item, pinned.as_deref(), options) {
            out.push(shape);
        }
    }
    out
}

/// The byte offset of `pat` at bracket depth 0.
fn top_level_find(s: &str, pat: &str) -> Option<usize> {
    let mut depth = 0i32;
    for (i, ch) in s.char_indices() {
        match ch {
            '(' | '[' | '{' => depth += 1,
            ')' | ']' | '}' => depth -= 1,
            _ => {}
        }
        if depth == 0 && s[i..].starts_with(pat) {
            return Some(i);
        }
    }
    None
}

fn operand(tok: &str, pinned: Option<&str>) -> Option<Operand> {
    let tok = tok.trim();
    if is_number(tok) {
        Some(Operand::Literal(tok.to_string()))
    } else if is_ident(tok) {
        Some(Operand::Named {
            letter: tok.to_string(),
            types: candidate_types(tok, pinned),
        })
    } else {
        None
    }
}

fn parse_item(
    item: &str,
    pinned: Option<&str>,
    options: &[(String, Option<String>)],
) -> Option<Shape> {
    let item = item.trim();
    // Calls: `name(...)` or `recv.name(...)`.
    if item.ends_with(')') {
        if let Some(open) = item.find('(') {
            let head = &item[..open];
            let inner = &item[open + 1..item.len() - 1];
            let params = parse_params(inner, options);
            if let Some((recv, name)) = head.split_once('.') {
                if is_ident(recv) && is_ident(name) {
                    return Some(Shape::Call {
                        recv: operand(recv, pinned),
                        name: name.to_string(),
                        params,
                    });
                }
            } else if is_ident(head) {
                return Some(Shape::Call {
                    recv: None,
                    name: head.to_string(),
                    params,
                });
            }
        }
    }
    // Index read / write: `v[i]`, `v[i] = x`.
    if let Some((lhs, rhs)) = item.split_once(" = ") {
        if let Some(recv) = lhs.strip_suffix(']').and_then(|l| l.split_once('[')) {
            if is_ident(recv.0) && is_ident(rhs.trim()) {
                return Some(Shape::Index {
                    recv: operand(recv.0, pinned)?,
                    set: true,
                });
            }
        }
    }
    if let Some(recv) = item.strip_suffix(']').and_then(|l| l.split_once('[')) {
        if is_ident(recv.0) && is_ident(recv.1) {
            return Some(Shape::Index {
                recv: operand(recv.0, pinned)?,
                set: false,
            });
        }
    }
    // Properties: `c.label`.
    if let Some((recv, name)) = item.split_once('.') {
        if is_ident(recv) && is_ident(name) {
            return Some(Shape::Prop {
                recv: operand(recv, pinned)?,
                name: name.to_string(),
            });
        }
    }
    // Operators.
    let toks: Vec<&str> = item.split_whitespace().collect();
    if toks.len() == 3 && ["+", "-", "*", "/", "==", "!="].contains(&toks[1]) {
        return Some(Shape::Binary {
            lhs: operand(toks[0], pinned)?,
            op: toks[1].to_string(),
            rhs: operand(toks[2], pinned)?,
        });
    }
    if toks.len() == 1 {
        if let Some(x) = toks[0].strip_prefix('-') {
            return Some(Shape::Neg(operand(x, pinned)?));
        }
    }
    None
}

fn parse_params(inner: &str, options: &[(String, Option<String>)]) -> Vec<Param> {
    split_top(inner, ',')
        .into_iter()
        .filter(|p| !p.is_empty())
        .map(|p| {
            if let Some(map) = p.strip_prefix("#{").and_then(|m| m.strip_suffix('}')) {
                let mut keys = Vec::new();
                for item in split_top(map, ',') {
                    for alt in item.split('|') {
                        let alt = alt.trim();
                        let key: String = alt
                            .chars()
                            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                            .collect();
                        let default = alt
                            .split_once(':')
                            .map(|(_, v)| v.trim().to_string())
                            .filter(|v| !v.is_empty() && !v.contains('|'));
                        if key == "options" {
                            keys.extend(options.iter().cloned());
                        } else if is_ident(&key) {
                            keys.push((key, default));
                        }
                    }
                }
                Param::Options(keys)
            } else if let Some(list) = p.strip_prefix('[').and_then(|m| m.strip_suffix(']')) {
                Param::List(
                    split_top(list, ',')
                        .into_iter()
                        .filter(|x| is_ident(x))
                        .collect(),
                )
            } else {
                Param::Plain(p)
            }
        })
        .collect()
}

/// Every script type the fuzzer can build, with snippets: the first builds a
/// typical valid value, the rest valid variants and deliberately degenerate
/// ones (empty, NaN, ±inf, singular, single-sample).
pub fn type_snippets(ty: &str) -> &'static [&'static str] {
    match ty {
        "Vector" => &[
            "vec([1.0, 2.0])",
            "vec([0.5, -1.0, 2.0, 0.25, 3.0, -2.0, 1.5])",
            "vec([0.1, 0.2, 0.3])",
            "zeros(0)",
            "vec([0.0 / 0.0, 1.0])",
            "vec([1.0 / 0.0, -1.0 / 0.0])",
            "vec([1e308, -1e308])",
        ],
        "Matrix" => &[
            "mat([[2.0, 1.0], [1.0, 3.0]])",
            "mat([[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]])",
            "eye(7)",
            "zeros(0, 0)",
            "zeros(2, 3)",
            "zeros(3, 3)",
            "mat([[0.0 / 0.0, 1.0], [1.0, 2.0]])",
            "mat([[1.0 / 0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])",
            "mat([[0.0 / 0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])",
        ],
        "Trajectory" => &[
            "demo(0)",
            "demo(1)",
            "trajectory([0.0], [[1.0]])",
            "trajectory([0.0, 1.0], [[0.0], [0.0 / 0.0]])",
            "trajectory([0.0, 1e-12], [[0.0, 1.0], [1.0, 0.0]])",
        ],
        "DMP" => &[
            "dmp_fit(demo(0))",
            "dmp_fit(demo(0), #{ kind: \"rhythmic\" })",
            "dmp_fit(demo(0), #{ kind: \"final_velocity\" })",
            "dmp_fit(demo(0), #{ formulation: \"pastor\", basis: 3 })",
        ],
        "ProMP" => &[
            "promp_fit([demo(0), demo(1), demo(2)], #{ basis: 5 })",
            "promp_fit([demo(0)], #{ basis: 3 })",
            "promp_fit([demo(0), demo(1), demo(2)], #{ basis: 4, method: \"em\", iterations: 3 })",
        ],
        "TrajDist" => &[
            "blend([promp_fit([demo(0), demo(1), demo(2)], #{ basis: 5 }), promp_fit([demo(1), demo(2), demo(3)], #{ basis: 5 })], [sigmoid(0.5, 0.1), 1.0 - sigmoid(0.5, 0.1)])",
            "blend([promp_fit([demo(0), demo(1)], #{ basis: 3 })], [1.0], #{ steps: 2 })",
        ],
        "Controller" => &[
            "promp_fit([demo(0), demo(1), demo(2)], #{ basis: 5 }).controller()",
            "blend([promp_fit([demo(0), demo(1)], #{ basis: 3 })], [1.0], #{ steps: 11 }).controller()",
        ],
        "Sequence" => &[
            "sequence([dmp_fit(demo(0), #{ kind: \"final_velocity\" }), dmp_fit(demo(1))], #{ names: [\"a\", \"b\"] })",
            "sequence([promp_fit([demo(0), demo(1)], #{ basis: 3 })])",
        ],
        "Activation" => &["sigmoid(0.5, 0.1)", "1.0 - sigmoid(0.5, 0.1)", "sigmoid(0.5, 1e-300)"],
        "Curve" => &[
            "curve(#{ label: \"a\", x: [1, 2, 3], mean: [0.0, 1.0, 2.0], std: [0.1, 0.1, 0.1] })",
            "curve(#{ label: \"b\", x: [1, 2], trials: [[1.0, 2.0], [2.0, 3.0]] })",
            "curve(#{ label: \"\", x: [], mean: [], std: [] })",
            "curve(#{ label: \"n\", x: [1, 2], mean: [0.0 / 0.0, 1.0], std: [0.1, 1.0 / 0.0] })",
        ],
        "Robot" => &["robot(\"planar7\")", "robot(\"kuka_lwr4\")", "robot(\"barrett_wam\")"],
        "Features" => &[
            "features(\"linear\")",
            "features(\"quadratic\")",
            "features(\"constant\")",
            "rbf_features([[0.0, 0.0], [1.0, 1.0]], 0.5)",
        ],
        "LinearGaussian" => &[
            "linear_gaussian(#{ mean: [0.0, 0.0], context_dim: 2 })",
            "linear_gaussian(#{ mean: [0.0, 0.0] })",
            "linear_gaussian(#{ mean: [0.0, 0.0, 0.0], std: 1e-300, context_dim: 2, features: \"quadratic\" })",
        ],
        "Mixture" => &[
            "mixture([linear_gaussian(#{ mean: [0.0, 0.0] }), linear_gaussian(#{ mean: [1.0, 1.0] })])",
            "mixture_around(linear_gaussian(#{ mean: [0.0, 0.0], context_dim: 2 }), #{ options: 3, seed: 1 })",
        ],
        "CrkrPolicy" => &[
            "crkr().update(linear_gaussian(#{ mean: [0.0, 0.0], context_dim: 2 }), samples([[0.0, 0.0], [1.0, 1.0], [0.5, 0.2]], [[0.1, 0.2], [0.3, 0.1], [0.0, 0.0]], [1.0, 2.0, 0.5]))",
        ],
        "Samples" => &[
            "samples([[0.0, 0.0], [1.0, 1.0], [0.5, 0.2]], [[0.1, 0.2], [0.3, 0.1], [0.0, 0.0]], [1.0, 2.0, 0.5])",
            "samples([[0.1, 0.2], [0.3, 0.1]], [1.0, 2.0])",
            "samples([[0.1, 0.2]], [0.0 / 0.0])",
        ],
        "Learner" => &[
            "reps()",
            "crkr()",
            "rwr()",
            "cmaes()",
            "gpreps(#{ initial_rollouts: 4, virtual_samples: 10, model_rollouts: 2, restarts: 0 })",
            "gp_direct(#{ initial_rollouts: 4, virtual_samples: 10, restarts: 0 })",
        ],
        "TaskModel" => &[
            "contextual_plant(#{ context_dim: 1, param_dim: 2 }).model(#{ contexts: [[0.1], [0.5], [-0.3], [0.8]], params: [[0.0, 0.0], [1.0, 0.5], [0.5, -0.5], [-1.0, 0.2]], restarts: 0 })",
        ],
        "Run" => &[
            "learn(sphere(#{ dim: 2 }), linear_gaussian(#{ mean: [0.0, 0.0] }), cmaes(), #{ iterations: 2, episodes: 4 })",
            "learn(contextual_quadratic(#{ context_dim: 2, param_dim: 2 }), linear_gaussian(#{ mean: [0.0, 0.0], context_dim: 2 }), reps(), #{ iterations: 2, episodes: 6, trials: 2 })",
        ],
        "Task" => &[
            "sphere(#{ dim: 2 })",
            "contextual_quadratic(#{ context_dim: 2, param_dim: 2 })",
            "contextual_nonlinear(#{ context_dim: 2, param_dim: 2 })",
            "contextual_plant(#{ context_dim: 2, param_dim: 2 })",
            "task(#{ name: \"q\", context_dim: 2, param_dim: 2, context: || [rand(), rand()], reward: |s, theta| -theta.norm() })",
        ],
        "HockeyTarget" => &["hockey_target()"],
        "HockeySequential" => &["hockey_sequential()"],
        "Tetherball" => &["tetherball()"],
        "LqChain" => &["lq_chain()", "lq_chain(#{ dim: 2, horizon: 2 })"],
        "PerStep" => &["per_step(linear_gaussian(#{ mean: [0.0], context_dim: 1 }), 3)"],
        "SharedStep" => &["shared_step(linear_gaussian(#{ mean: [0.0], context_dim: 2 }), 3)"],
        "GP" => &[
            "gp_fit([0.0, 1.0, 2.0, 3.0], [0.5, 1.0, 0.0, -1.0], #{ seed: 1, restarts: 0, max_iterations: 5 })",
            "gp_fit([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]], [[1.0, 0.0], [2.0, 1.0], [0.0, 3.0]], #{ hyper: [#{ lengthscales: [1.0, 1.0], signal_std: 1.0, noise_std: 0.1 }, #{ lengthscales: [2.0, 0.5], signal_std: 2.0, noise_std: 0.0 }] })",
            "gp_fit([0.0, 1.0, 2.0, 3.0, 4.0], [1.0, 2.0, 1.0, 0.0, 1.0], #{ sparse: true, inducing: 2, restarts: 0, max_iterations: 5, seed: 2 })",
        ],
        "float" => &["2.0 / 3.0", "0.0 / 0.0", "1e308", "-0.0"],
        "int" => &["7", "0", "-1", "9223372036854775807"],
        _ => &[],
    }
}

/// Every type with snippets, in a fixed order.
pub const TYPES: &[&str] = &[
    "Vector",
    "Matrix",
    "Trajectory",
    "DMP",
    "ProMP",
    "TrajDist",
    "Sequence",
    "Controller",
    "Activation",
    "Curve",
    "Robot",
    "Features",
    "LinearGaussian",
    "Mixture",
    "CrkrPolicy",
    "Samples",
    "Learner",
    "Run",
    "Task",
    "HockeyTarget",
    "HockeySequential",
    "Tetherball",
    "LqChain",
    "PerStep",
    "SharedStep",
    "GP",
    "TaskModel",
    "float",
    "int",
];

/// The script types a receiver name in a signature may stand for. A pinned
/// type (`(LinearGaussian)` or `Vector:`) wins; a name the table does not
/// know stands for every type, so a new one is still called (a wrong type
/// shows up as "function not found", which is not a failure).
pub fn candidate_types(letter: &str, pinned: Option<&str>) -> Vec<String> {
    if let Some(p) = pinned {
        if !type_snippets(p).is_empty() {
            return vec![p.to_string()];
        }
    }
    let known: &[&str] = match letter {
        "v" | "w" => &["Vector"],
        "m" => &["Matrix", "Mixture", "TaskModel"],
        "M" | "N" => &["Matrix"],
        "tr" => &["Trajectory"],
        "d" => &["DMP", "TrajDist"],
        "p" | "q" => &["ProMP", "LinearGaussian", "CrkrPolicy", "PerStep"],
        "k" => &["CrkrPolicy"],
        "c" => &["Curve"],
        "r" => &["Robot", "Run"],
        "run" => &["Run"],
        "ctrl" => &["Controller"],
        "seq" => &["Sequence"],
        "d1" | "d2" => &["DMP", "ProMP", "Sequence"],
        "a" | "b" => &["Vector", "Matrix", "Activation"],
        "s" => &["Activation", "Samples", "Vector", "float"],
        "f" => &["Features"],
        "g" => &["GP"],
        "x" => &["float", "Samples"],
        "l" | "learner" => &["Learner"],
        "t" => &[
            "Task",
            "HockeyTarget",
            "HockeySequential",
            "Tetherball",
            "LqChain",
        ],
        _ => TYPES,
    };
    known.iter().map(|s| s.to_string()).collect()
}

/// Typical valid values of a parameter, by function and parameter name
/// (empty when the table does not know the name: then any value is tried).
pub fn valid_args(func: &str, param: &str) -> &'static [&'static str] {
    match (func, param) {
        ("mat", "rows") => return &["[[1.0, 2.0], [3.0, 4.0]]"],
        ("mirror", "theta") => return &["tetherball().demo_theta()", "[0.1, 0.2]"],
        ("per_step", "horizon") => return &["3"],
        ("per_step", "p") => return &["linear_gaussian(#{ mean: [0.0], context_dim: 1 })"],
        ("shared_step", "horizon") => return &["3"],
        ("shared_step", "p") => return &["linear_gaussian(#{ mean: [0.0], context_dim: 2 })"],
        ("zeros", _) | ("ones", _) | ("eye", _) => return &["3", "2"],
        ("linspace", "a") => return &["0.0"],
        ("linspace", "b") => return &["1.0"],
        ("linspace", "n") => return &["11"],
        ("fk" | "fk_pose" | "link_positions" | "jacobian", "q") => {
            return &["[0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.1]"]
        }
        ("ik", "target") => return &["[0.5, 0.5]", "[0.3, 0.2, 0.5]"],
        ("gp_fit", "inputs") => return &["[0.0, 1.0, 2.0, 3.0]", "[[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [3.0, 1.0]]"],
        ("gp_fit", "targets") => return &["[0.5, 1.0, 0.0, -1.0]", "[[1.0, 0.0], [2.0, 1.0], [0.0, 3.0], [1.0, 1.0]]"],
        ("predict" | "sample", "x" | "xs") => return &["1.5", "[[0.5, 1.0], [2.0, 2.0]]", "linspace(0.0, 3.0, 4)"],
        ("ik", "q0") => return &["[0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.1]"],
        ("condition", "y") => return &["vec([0.2, 0.3])"],
        ("rbf_features", "width") => return &["0.5"],
        ("samples", "params") => return &["[[0.1, 0.2], [0.3, 0.1], [0.0, 0.0]]"],
        ("samples", "contexts") => return &["[[0.0, 0.0], [1.0, 1.0], [0.5, 0.2]]"],
        ("samples", "returns") => return &["[1.0, 2.0, 0.5]"],
        ("load", "path") => return valid_args("", "load_path"),
        ("animate", "path") => return &["\"out.gif\""],
        ("trajectory", "times") => return &["[0.0, 0.5, 1.0]"],
        ("trajectory", "positions" | "velocities") => {
            return &["[[0.0, 1.0], [0.5, 1.5], [1.0, 2.0]]"]
        }
        ("sweep", "f") => return &["|cfg, seed| cfg.a * 1.0", "|cfg, seed| #{ final_return: seed }"],
        ("results", "dir") => {
            return &["{ sweep(#{ grid: #{ a: [1, 2] }, out: \"store\" }, |c, s| c.a * 1.0); \"store\" }"]
        }
        ("plot_arm", "trajs") => {
            return &["[trajectory([0.0, 1.0], [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.1]])]"]
        }
        _ => {}
    }
    match param {
        "t" | "t0" => &["0.5", "0.0", "1.0"],
        "y" => &["vec([0.2, 0.3])"],
        "sigma" => &["1e-4"],
        "times" => &["linspace(0.0, 1.0, 11)", "[0.0, 0.5, 1.0]"],
        "n" => &["3", "1"],
        "k" => &["0", "1"],
        "path" => &["\"out.svg\"", "\"out.png\"", "\"out.json\"", "\"out.csv\""],
        "path_or_glob" => &["{ save_demos([demo(0), demo(1)], \"demos.csv\"); \"demos.csv\" }"],
        "path_or_name" => &["\"planar7\""],
        "load_path" => &["{ save(dmp_fit(demo(0)), \"obj.json\"); \"obj.json\" }"],
        "demos" | "trajs" => &["[demo(0), demo(1), demo(2)]"],
        "traj" => &["demo(0)"],
        "theta" => &["vec([0.1, 0.2])"],
        "s" => &["vec([0.1, 0.2])", "[0.1, 0.2]"],
        "q" | "q0" => &["[0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.1]"],
        "target" => &["[0.5, 0.5]"],
        "i" | "j" => &["0", "1"],
        "x" => &["1.5", "vec([1.0, 2.0])"],
        "digits" => &["4"],
        "decimals" => &["2"],
        "rows" | "cols" => &["2", "3"],
        "array" => &["[1.0, 2.0, 3.0]"],
        "name" => &["\"linear\""],
        "stage" => &["\"plant\""],
        "centres" => &["[[0.0, 0.0], [1.0, 1.0]]"],
        "width" => &["0.1"],
        "context_dim" | "dim" => &["2"],
        "b" => &["vec([1.0, 2.0])"],
        "w" => &["vec([1.0, 2.0])"],
        "v" => &["vec([1.0, 2.0])"],
        "value" => &["vec([1.0, 2.0])", "demo(0)", "dmp_fit(demo(0))"],
        "outcome" => &["hockey_target().rollout(hockey_target().sample_context(), hockey_target().demo_theta())"],
        "step_policy" => &["hockey_sequential().initial_step_policy()"],
        "policy" => &["linear_gaussian(#{ mean: [0.0, 0.0] })"],
        "task" => &["sphere(#{ dim: 2 })"],
        "learner" => &["cmaes()"],
        "samples" => &["samples([[0.1, 0.2], [0.3, 0.1]], [1.0, 2.0])"],
        "robot" => &["robot(\"planar7\")"],
        "ps" => &["[promp_fit([demo(0), demo(1), demo(2)], #{ basis: 5 })]"],
        "curves" => &["[curve(#{ label: \"a\", x: [1, 2, 3], mean: [0.0, 1.0, 2.0], std: [0.1, 0.1, 0.1] })]"],
        _ => &[],
    }
}

/// Typical valid values of a parameter that depend on the receiver's type
/// (a task's context, a policy's θ), written in terms of the receiver `R0`.
pub fn valid_for_receiver(func: &str, ty: &str, param: &str) -> Option<&'static str> {
    let sim = matches!(ty, "HockeyTarget" | "HockeySequential" | "Tetherball");
    if (func, ty, param) == ("step", "HockeySequential", "theta") {
        return Some("zeros(7)");
    }
    match (param, ty) {
        ("s", "Task" | "HockeyTarget" | "Tetherball") => Some("R0.sample_context()"),
        ("s", "HockeySequential") => Some("[1.7, 0.75]"),
        ("s", "LinearGaussian" | "CrkrPolicy" | "Mixture") => Some("zeros(R0.context_dim())"),
        ("theta", _) if sim => Some("R0.demo_theta()"),
        ("theta", "Task") => Some("zeros(R0.param_dim())"),
        ("theta", "LinearGaussian" | "CrkrPolicy" | "Mixture") => Some("zeros(R0.dim())"),
        ("theta", "DMP" | "Sequence") => Some("R0.params()"),
        ("outcome", _) if sim => Some("R0.rollout(R0.sample_context(), R0.demo_theta())"),
        ("y", "ProMP") => Some("zeros(R0.dof())"),
        _ => None,
    }
}

/// A valid options map for functions that require some keys (empty when
/// `#{}` will do, or the table does not know the function).
pub fn valid_options(func: &str) -> Option<&'static str> {
    match func {
        "curve" => Some("#{ label: \"a\", x: [1, 2, 3], mean: [0.0, 1.0, 2.0], std: [0.1, 0.1, 0.1] }"),
        "linear_gaussian" => Some("#{ mean: [0.0, 0.0] }"),
        "task" => Some("#{ name: \"q\", context_dim: 1, param_dim: 2, context: || [rand()], reward: |s, theta| -theta.norm() }"),
        "condition" => Some("#{ pos: [0.0, 1.0] }"),
        "handover" => Some("#{ at: 0.5, width: 0.05 }"),
        "sweep" => Some("#{ grid: #{ a: [1, 2] }, repetitions: 2, out: \"store\" }"),
        // The default 60 frames take about 6 s of valid work in the dev build.
        "animate" => Some("#{ frames: 3 }"),
        // Few optimiser steps: the fuzzer's cases have a wall-clock limit.
        "gp_fit" => Some("#{ restarts: 0, max_iterations: 5, seed: 1 }"),
        "model" => Some("#{ contexts: [[0.1], [0.5], [-0.3]], params: [[0.0, 0.0], [1.0, 0.5], [0.5, -0.5]], restarts: 0 }"),
        "gpreps" => Some("#{ initial_rollouts: 4, virtual_samples: 10, model_rollouts: 2, restarts: 0 }"),
        "gp_direct" => Some("#{ initial_rollouts: 4, virtual_samples: 10, restarts: 0 }"),
        _ => None,
    }
}

/// Typical valid values of an option key (empty when unknown).
pub fn valid_option(key: &str) -> &'static [&'static str] {
    match key {
        "basis" => &["5"],
        "kind" => &["\"discrete\"", "\"rhythmic\""],
        "formulation" => &["\"pastor\""],
        "alpha" => &["25.0"],
        "beta" => &["6.25"],
        "ridge" => &["1e-6"],
        "period" => &["1.0"],
        "tau" => &["1.0", "2.0"],
        "dt" => &["0.01"],
        "duration" => &["1.0"],
        "start" | "goal" | "goal_vel" | "pos" | "vel" => &["[0.0, 1.0]"],
        "select" => &["[\"goal\"]", "[\"weights\"]"],
        "width" => &["0.1"],
        "at" => &["0.5"],
        "horizon" => &["1.5"],
        "method" => &["\"em\""],
        "noise" => &["0.01"],
        "iterations" => &["3"],
        "episodes" => &["4"],
        "trials" => &["2"],
        "seed" => &["1"],
        "times" => &["linspace(0.0, 1.0, 11)"],
        "steps" => &["11"],
        "velocities" => &["false"],
        "dofs" => &["[0]"],
        "sigma" => &["1e-6"],
        "system" => &["\"double_integrator\""],
        "y0" => &["[0.0, 0.0, 0.0, 0.0]"],
        "samples" => &["2"],
        "labels" => &["[\"a\"]"],
        "title" | "xlabel" | "ylabel" | "label" => &["\"t\""],
        "log_x" => &["true"],
        "height" | "width_px" => &["200"],
        "every" => &["5"],
        "points" => &["[[0.5, 0.5]]"],
        "tip" => &["\"link3\""],
        "tolerance" => &["1e-4"],
        "max_iterations" => &["50"],
        "damping" => &["0.01"],
        "epsilon" => &["0.5"],
        "features" => &["\"linear\""],
        "min_eig" => &["1e-8"],
        "shrink" => &["0.1"],
        "lambda" => &["1.0"],
        "kernel" => &["\"gaussian\""],
        "bandwidth" => &["1.0"],
        "cost_scale" => &["1.0"],
        "max_samples" => &["10"],
        "temperature" => &["0.5"],
        "popsize" => &["6"],
        "mean" => &["[0.0, 0.0]"],
        "std" => &["0.5"],
        "context_dim" | "param_dim" | "dim" => &["2"],
        "frames" => &["3"],
        "delay" => &["50"],
        "sparse" => &["\"auto\"", "true"],
        "inducing" | "sparse_above" | "hyper_subset" => &["3"],
        "restarts" => &["0"],
        "sampling" => &["\"balanced\"", "\"gating\""],
        "gating_step" => &["0.1"],
        "noise_floor" => &["0.01"],
        "joint" => &["true", "false"],
        "hyper" => &["#{ lengthscales: [1.0], signal_std: 1.0, noise_std: 0.1 }"],
        _ => &[],
    }
}

/// Arguments of any parameter that are wrong or at an edge: every kind of
/// number edge, empty and ragged arrays, wrong types, unknown options and
/// options of the wrong type. Huge values are requested through constructor
/// calls (the arguments themselves stay small to write).
pub const EDGE: &[&str] = &[
    "0",
    "-1",
    "1",
    "0.0",
    "-0.5",
    "1e-300",
    "1e-9",
    "1e9",
    "100000",
    "1e308",
    "-1e308",
    "4294967296",
    "9223372036854775807",
    "(-9223372036854775807 - 1)",
    "0.0 / 0.0",
    "1.0 / 0.0",
    "-1.0 / 0.0",
    "[]",
    "[[]]",
    "[[1, 2], [3]]",
    "[1, \"a\"]",
    "[0.0 / 0.0, 1.0]",
    "[1.0 / 0.0, -1.0 / 0.0]",
    "\"\"",
    "\"nonsense\"",
    "\"/nonexistent/dir/out.png\"",
    "#{}",
    "#{ nonsense_key: 1 }",
    "#{ basis: \"x\" }",
    "()",
    "true",
    "'c'",
    "|x| x",
    "zeros(0)",
    "zeros(0, 0)",
    "zeros(100000)",
    // 8 MB: large, but cheap to build, so what breaks is the function given
    // it (anything quadratic in it), not the argument's construction; 80 MB
    // versions made the run's page faulting dominate on a shared machine.
    "zeros(1000000)",
    "vec([0.0 / 0.0])",
    "[[0.0 / 0.0, 1.0], [1.0, 0.0 / 0.0]]",
    "mat([[1.0 / 0.0, 0.0], [0.0, 1.0]])",
    "[demo(0), 1]",
    // Sizes that do not match the valid values' (2 entries, 2 x 2).
    "vec([1.0, 2.0, 3.0])",
    "mat([[1.0, 2.0, 3.0]])",
    "[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]",
];

/// Values of an option key that are wrong or at an edge (the same pool, minus
/// the map literals, which are added as whole-map variants instead).
pub fn edge_option_values() -> impl Iterator<Item = &'static str> {
    EDGE.iter().copied().filter(|e| !e.starts_with("#{"))
}

/// Helpers every case may call: `demo(k)`, a smooth 2-DOF demonstration over
/// [0, 1] that differs a little with `k`.
pub const PRELUDE: &str = "fn demo(k) { let ts = []; let q = []; for i in 0..21 { let t = i / 20.0; ts.push(t); q.push([sin(t * 3.0) + k * 0.1, t * t - k * 0.05]); } trajectory(ts, q) }";
