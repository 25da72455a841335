//! The conventions every binding follows, in one place: how a domain registers
//! functions with their one-line help (`Registrar`), how options maps are
//! checked (`Opts`), how script values become vectors and matrices (numbers may
//! be integers or floats), how crate errors become Rhai errors, and `guard`,
//! which turns a panic inside a native function into a script error instead of
//! letting it cross into the engine.

use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use rhai::{Array, Dynamic, Engine, EvalAltResult, Map, Position, RhaiNativeFunc, Variant, AST};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, Once, RwLock};

/// The result type of every native function.
pub type RResult<T> = Result<T, Box<EvalAltResult>>;

/// A script error with a message (the engine adds the position of the call).
pub fn err(msg: impl Into<String>) -> Box<EvalAltResult> {
    EvalAltResult::ErrorRuntime(Dynamic::from(msg.into()), Position::NONE).into()
}

impl From<crate::Error> for Box<EvalAltResult> {
    fn from(e: crate::Error) -> Self {
        err(e.to_string())
    }
}

// ---------------------------------------------------------------- panics ----

static ACTIVE_GUARDS: AtomicUsize = AtomicUsize::new(0);
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);
static HOOK: Once = Once::new();

/// Install (once per process) a panic hook that stays silent while a [`guard`]
/// is active and remembers the panic's message and Rust location for it; outside
/// a guard it defers to the previous hook.
pub fn install_panic_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if ACTIVE_GUARDS.load(Ordering::SeqCst) > 0 {
                let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
                    (*s).to_string()
                } else if let Some(s) = info.payload().downcast_ref::<String>() {
                    s.clone()
                } else {
                    "unknown panic".to_string()
                };
                let place = info
                    .location()
                    .map(|l| format!(" at {}:{}", l.file(), l.line()))
                    .unwrap_or_default();
                if let Ok(mut last) = LAST_PANIC.lock() {
                    *last = Some(format!("{msg}{place}"));
                }
            } else {
                previous(info);
            }
        }));
    });
}

/// Run `f`, turning a panic into a script error that says it is a modpol bug and
/// where it happened. Every native function body goes through this.
pub fn guard<T>(f: impl FnOnce() -> RResult<T>) -> RResult<T> {
    install_panic_hook();
    ACTIVE_GUARDS.fetch_add(1, Ordering::SeqCst);
    let out = catch_unwind(AssertUnwindSafe(f));
    ACTIVE_GUARDS.fetch_sub(1, Ordering::SeqCst);
    match out {
        Ok(r) => r,
        Err(_) => {
            let what = LAST_PANIC
                .lock()
                .ok()
                .and_then(|mut l| l.take())
                .unwrap_or_else(|| "unknown panic".into());
            Err(err(format!(
                "internal error in modpol (this is a bug, please report it): {what}"
            )))
        }
    }
}

// ---------------------------------------------------------- conversions ----

/// A number from an integer or a float.
pub fn num(d: &Dynamic, what: &str) -> RResult<f64> {
    if let Ok(x) = d.as_float() {
        Ok(x)
    } else if let Ok(i) = d.as_int() {
        Ok(i as f64)
    } else {
        Err(err(format!(
            "{what} must be a number, got {}",
            type_name(d)
        )))
    }
}

/// An integer (a float with no fractional part is accepted too).
pub fn int(d: &Dynamic, what: &str) -> RResult<i64> {
    if let Ok(i) = d.as_int() {
        Ok(i)
    } else if let Ok(x) = d.as_float() {
        if x.fract() == 0.0 && x.is_finite() {
            Ok(x as i64)
        } else {
            Err(err(format!("{what} must be a whole number, got {x}")))
        }
    } else {
        Err(err(format!(
            "{what} must be a whole number, got {}",
            type_name(d)
        )))
    }
}

/// A non-negative count.
pub fn count(d: &Dynamic, what: &str) -> RResult<usize> {
    let i = int(d, what)?;
    usize::try_from(i).map_err(|_| err(format!("{what} must not be negative, got {i}")))
}

/// [`vector`] for an argument the callee owns: a Vector is moved out, not
/// copied.
pub fn vector_owned(d: Dynamic, what: &str) -> RResult<Vector> {
    if d.is::<Vector>() {
        return Ok(d.cast::<Vector>());
    }
    vector(&d, what)
}

/// A vector from a `Vector` or an array of numbers.
pub fn vector(d: &Dynamic, what: &str) -> RResult<Vector> {
    // Borrow rather than clone the Dynamic: one copy of the data, not two.
    if let Some(v) = d.read_lock::<Vector>() {
        return Ok(v.clone());
    }
    if let Some(a) = d.clone().try_cast::<Array>() {
        let xs = a
            .iter()
            .enumerate()
            .map(|(i, x)| num(x, &format!("{what}[{i}]")))
            .collect::<RResult<Vec<f64>>>()?;
        return Ok(Vector::from_vec(xs));
    }
    if let Some(m) = d.clone().try_cast::<Matrix>() {
        if m.ncols() == 1 {
            return Ok(m.column(0).into_owned());
        }
    }
    if d.is::<f64>() || d.is::<i64>() {
        return Ok(Vector::from_element(1, num(d, what)?));
    }
    Err(err(format!(
        "{what} must be a Vector or an array of numbers, got {}",
        type_name(d)
    )))
}

/// A matrix from a `Matrix` or an array of rows (arrays or Vectors).
pub fn matrix(d: &Dynamic, what: &str) -> RResult<Matrix> {
    if let Some(m) = d.clone().try_cast::<Matrix>() {
        return Ok(m);
    }
    if let Some(rows) = d.clone().try_cast::<Array>() {
        if rows.is_empty() {
            return Ok(Matrix::zeros(0, 0));
        }
        let rows = rows
            .iter()
            .enumerate()
            .map(|(i, r)| vector(r, &format!("{what} row {i}")))
            .collect::<RResult<Vec<Vector>>>()?;
        let cols = rows[0].len();
        if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != cols) {
            return Err(err(format!(
                "{what} must have rows of equal length: row 0 has {cols}, row {i} has {}",
                r.len()
            )));
        }
        return Ok(Matrix::from_fn(rows.len(), cols, |i, j| rows[i][j]));
    }
    Err(err(format!(
        "{what} must be a Matrix or an array of rows, got {}",
        type_name(d)
    )))
}

/// A matrix, or a number `x` meaning `x·I` of size `n`.
pub fn matrix_or_scalar(d: &Dynamic, n: usize, what: &str) -> RResult<Matrix> {
    if d.is::<f64>() || d.is::<i64>() {
        Ok(Matrix::identity(n, n) * num(d, what)?)
    } else {
        matrix(d, what)
    }
}

/// Every element of an array cast to `T` (e.g. an array of trajectories).
pub fn array_of<T: Variant + Clone>(d: &Dynamic, what: &str, elem: &str) -> RResult<Vec<T>> {
    let a = d.clone().try_cast::<Array>().ok_or_else(|| {
        err(format!(
            "{what} must be an array of {elem}, got {}",
            type_name(d)
        ))
    })?;
    a.into_iter()
        .enumerate()
        .map(|(i, x)| {
            let tn = type_name(&x);
            x.try_cast::<T>()
                .ok_or_else(|| err(format!("{what}[{i}] must be a {elem}, got {tn}")))
        })
        .collect()
}

/// A vector as a Rhai array of floats.
pub fn to_array(v: &Vector) -> Array {
    v.iter().map(|&x| Dynamic::from_float(x)).collect()
}

/// A user-facing type name ("Vector" rather than nalgebra's generic name).
pub fn type_name(d: &Dynamic) -> String {
    let n = d.type_name();
    if n.contains("Matrix<f64, Dyn, Const<1>") {
        "Vector".into()
    } else if n.contains("Matrix<f64, Dyn, Dyn") {
        "Matrix".into()
    } else if n.contains("::") {
        n.rsplit("::").next().unwrap_or(n).into()
    } else {
        n.into()
    }
}

// -------------------------------------------------------------- options ----

/// A checked options map: unknown keys are an error that names the accepted
/// ones; typed getters turn a wrong type into a clear error.
pub struct Opts {
    map: Map,
    func: String,
}

impl Opts {
    /// Check `map` against the keys `func` accepts.
    pub fn new(map: &Map, func: &str, allowed: &[&str]) -> RResult<Self> {
        let mut unknown: Vec<&str> = map
            .keys()
            .map(|k| k.as_str())
            .filter(|k| !allowed.contains(k))
            .collect();
        if !unknown.is_empty() {
            unknown.sort();
            return Err(err(format!(
                "{func}: unknown option{} {}; accepted options are: {}",
                if unknown.len() > 1 { "s" } else { "" },
                unknown.join(", "),
                allowed.join(", ")
            )));
        }
        Ok(Opts {
            map: map.clone(),
            func: func.to_string(),
        })
    }

    /// An empty options map (for the overload without options).
    pub fn empty(func: &str) -> Self {
        Opts {
            map: Map::new(),
            func: func.to_string(),
        }
    }

    fn what(&self, key: &str) -> String {
        format!("{}: option `{key}`", self.func)
    }

    /// The raw value of `key`, if present (unit `()` counts as absent).
    pub fn get(&self, key: &str) -> Option<&Dynamic> {
        self.map.get(key).filter(|d| !d.is_unit())
    }

    /// True when `key` was given.
    pub fn has(&self, key: &str) -> bool {
        self.get(key).is_some()
    }

    /// A number, or `default`.
    pub fn f64(&self, key: &str, default: f64) -> RResult<f64> {
        Ok(self.f64_opt(key)?.unwrap_or(default))
    }

    /// A number, if given.
    pub fn f64_opt(&self, key: &str) -> RResult<Option<f64>> {
        self.get(key).map(|d| num(d, &self.what(key))).transpose()
    }

    /// A positive finite number, or `default`.
    pub fn positive(&self, key: &str, default: f64) -> RResult<f64> {
        let x = self.f64(key, default)?;
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(err(format!(
                "{} must be a positive number, got {x}",
                self.what(key)
            )))
        }
    }

    /// A count, or `default`.
    pub fn usize(&self, key: &str, default: usize) -> RResult<usize> {
        Ok(self.usize_opt(key)?.unwrap_or(default))
    }

    /// A count, if given.
    pub fn usize_opt(&self, key: &str) -> RResult<Option<usize>> {
        self.get(key).map(|d| count(d, &self.what(key))).transpose()
    }

    /// A seed, if given.
    pub fn seed_opt(&self, key: &str) -> RResult<Option<u64>> {
        self.get(key)
            .map(|d| int(d, &self.what(key)).map(|i| i as u64))
            .transpose()
    }

    /// A boolean, or `default`.
    pub fn bool(&self, key: &str, default: bool) -> RResult<bool> {
        match self.get(key) {
            None => Ok(default),
            Some(d) => d
                .as_bool()
                .map_err(|t| err(format!("{} must be true or false, got {t}", self.what(key)))),
        }
    }

    /// A string, if given.
    pub fn string_opt(&self, key: &str) -> RResult<Option<String>> {
        self.get(key)
            .map(|d| {
                d.clone()
                    .into_string()
                    .map_err(|t| err(format!("{} must be a string, got {t}", self.what(key))))
            })
            .transpose()
    }

    /// One of `choices`, or `default`.
    pub fn choice(&self, key: &str, choices: &[&str], default: &str) -> RResult<String> {
        let s = self.string_opt(key)?.unwrap_or_else(|| default.to_string());
        if choices.contains(&s.as_str()) {
            Ok(s)
        } else {
            Err(err(format!(
                "{} must be one of {}, got \"{s}\"",
                self.what(key),
                choices
                    .iter()
                    .map(|c| format!("\"{c}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    }

    /// A vector, if given.
    pub fn vector_opt(&self, key: &str) -> RResult<Option<Vector>> {
        self.get(key)
            .map(|d| vector(d, &self.what(key)))
            .transpose()
    }

    /// A matrix, if given.
    pub fn matrix_opt(&self, key: &str) -> RResult<Option<Matrix>> {
        self.get(key)
            .map(|d| matrix(d, &self.what(key)))
            .transpose()
    }

    /// An array of numbers (as `Vec<f64>`), if given.
    pub fn floats_opt(&self, key: &str) -> RResult<Option<Vec<f64>>> {
        Ok(self.vector_opt(key)?.map(|v| v.as_slice().to_vec()))
    }

    /// A list of strings (a single string counts as a list of one), if given.
    pub fn strings_opt(&self, key: &str) -> RResult<Option<Vec<String>>> {
        let Some(d) = self.get(key) else {
            return Ok(None);
        };
        if let Ok(s) = d.clone().into_string() {
            return Ok(Some(vec![s]));
        }
        array_of::<rhai::ImmutableString>(d, &self.what(key), "string")
            .map(|v| Some(v.into_iter().map(|s| s.to_string()).collect()))
    }
}

// ------------------------------------------------------- shared state ----

thread_local! {
    static THREAD_RNG: std::cell::RefCell<Option<Rng>> = const { std::cell::RefCell::new(None) };
}

/// Run `f` with `rng` standing in for the runtime generator on this thread, so
/// that `rand()`/`randn()` inside script closures called from parallel Rust
/// code (one episode each) draw from that episode's own stream: reproducible at
/// any thread count. Restores the previous state afterwards, even on a panic.
pub fn with_thread_rng<T>(rng: Rng, f: impl FnOnce() -> T) -> T {
    struct Restore(Option<Rng>);
    impl Drop for Restore {
        fn drop(&mut self) {
            let prev = self.0.take();
            THREAD_RNG.with(|cell| *cell.borrow_mut() = prev);
        }
    }
    let prev = THREAD_RNG.with(|cell| cell.borrow_mut().replace(rng));
    let _restore = Restore(prev);
    f()
}

/// State the bindings share with the runtime: the seeded generator behind
/// `seed()`, `rand()`, `randn()` and every default seed, the AST being run
/// (needed to call script closures from Rust, also from rayon threads), and
/// the quiet flag.
#[derive(Clone)]
pub struct ScriptEnv {
    rng: Arc<Mutex<Rng>>,
    ast: Arc<RwLock<Arc<AST>>>,
}

impl ScriptEnv {
    /// A fresh environment seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        ScriptEnv {
            rng: Arc::new(Mutex::new(crate::rng::from_seed(seed))),
            ast: Arc::new(RwLock::new(Arc::new(AST::empty()))),
        }
    }

    /// Re-seed the runtime generator (`seed(n)` in scripts).
    pub fn reseed(&self, seed: u64) {
        let mut g = self.rng.lock().unwrap_or_else(|p| p.into_inner());
        *g = crate::rng::from_seed(seed);
    }

    /// Run `f` with the generator in force on this thread: an episode's own
    /// stream while [`with_thread_rng`] is active (closures called from the
    /// learning loop), otherwise the runtime generator.
    pub fn with_rng<T>(&self, f: impl FnOnce(&mut Rng) -> T) -> T {
        let mut f = Some(f);
        let local = THREAD_RNG.with(|cell| {
            let mut slot = cell.borrow_mut();
            slot.as_mut().map(|g| (f.take().expect("taken once"))(g))
        });
        match local {
            Some(out) => out,
            None => {
                let mut g = self.rng.lock().unwrap_or_else(|p| p.into_inner());
                (f.take().expect("not taken above"))(&mut g)
            }
        }
    }

    /// A seed drawn from the runtime generator: the default for every `seed`
    /// option, so an unseeded call is still reproducible from the script's seed.
    pub fn next_seed(&self) -> u64 {
        use rand::RngCore;
        self.with_rng(|r| r.next_u64())
    }

    /// `opts.seed` if given, else [`ScriptEnv::next_seed`].
    pub fn seed_from(&self, opts: &Opts, key: &str) -> RResult<u64> {
        Ok(match opts.seed_opt(key)? {
            Some(s) => s,
            None => self.next_seed(),
        })
    }

    /// The AST the runtime is currently evaluating (its functions and closures).
    pub fn current_ast(&self) -> Arc<AST> {
        self.ast.read().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Set the AST being evaluated (done by the runtime and the REPL).
    pub fn set_current_ast(&self, ast: Arc<AST>) {
        *self.ast.write().unwrap_or_else(|p| p.into_inner()) = ast;
    }
}

// ----------------------------------------------------------------- docs ----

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
}

/// The documentation of every registered function, in registration order.
#[derive(Clone, Debug, Default)]
pub struct Docs {
    entries: Vec<DocEntry>,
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
            }
            out.push('\n');
        }
        out
    }
}

// ------------------------------------------------------------ saveables ----

type ToJson = Box<dyn Fn(&Dynamic) -> Option<serde_json::Value> + Send + Sync>;
type FromJson = Box<dyn Fn(serde_json::Value) -> Result<Dynamic, String> + Send + Sync>;

/// The types `save` and `load` know, by type tag.
#[derive(Default)]
pub struct Saveables {
    kinds: BTreeMap<String, (ToJson, FromJson)>,
}

impl Saveables {
    /// The tag and JSON of a value, if its type is saveable.
    pub fn to_json(&self, d: &Dynamic) -> Option<(String, serde_json::Value)> {
        self.kinds
            .iter()
            .find_map(|(tag, (to, _))| to(d).map(|v| (tag.clone(), v)))
    }

    /// Rebuild a value from its tag and JSON.
    pub fn from_json(&self, tag: &str, v: serde_json::Value) -> Result<Dynamic, String> {
        match self.kinds.get(tag) {
            Some((_, from)) => from(v),
            None => Err(format!(
                "unknown object type \"{tag}\" (known: {})",
                self.kinds.keys().cloned().collect::<Vec<_>>().join(", ")
            )),
        }
    }

    /// The known tags.
    pub fn tags(&self) -> Vec<String> {
        self.kinds.keys().cloned().collect()
    }
}

// ------------------------------------------------------------ registrar ----

/// What each domain's `register` function receives: the engine, the docs, the
/// saveable types and the shared environment, with the current domain name.
pub struct Registrar<'a> {
    /// The engine being configured (for getters, operators and anything the
    /// helpers below do not cover; document those with [`Registrar::doc`]).
    pub engine: &'a mut Engine,
    docs: &'a mut Docs,
    saveables: &'a mut Saveables,
    env: ScriptEnv,
    domain: String,
}

impl<'a> Registrar<'a> {
    /// A registrar over the given parts.
    pub fn new(
        engine: &'a mut Engine,
        docs: &'a mut Docs,
        saveables: &'a mut Saveables,
        env: ScriptEnv,
    ) -> Self {
        Registrar {
            engine,
            docs,
            saveables,
            env,
            domain: "general".into(),
        }
    }

    /// Set the domain that following registrations are grouped under in `modpol doc`.
    pub fn domain(&mut self, name: &str) -> &mut Self {
        self.domain = name.to_string();
        self
    }

    /// The shared environment (seeded generator, current AST).
    pub fn env(&self) -> ScriptEnv {
        self.env.clone()
    }

    /// Register a native function with its signature and one line of help.
    /// The body should return `RResult` and run inside [`guard`].
    pub fn func<A: 'static, const N: usize, const X: bool, R: Variant + Clone, const F: bool>(
        &mut self,
        name: &str,
        signature: &str,
        help: &str,
        f: impl RhaiNativeFunc<A, N, X, R, F> + Send + Sync + 'static,
    ) -> &mut Self {
        self.engine.register_fn(name, f);
        self.doc(name, signature, help)
    }

    /// Add a documentation entry for something registered directly on the engine
    /// (a getter, an operator, an indexer).
    pub fn doc(&mut self, name: &str, signature: &str, help: &str) -> &mut Self {
        self.docs.entries.push(DocEntry {
            domain: self.domain.clone(),
            name: name.to_string(),
            signature: signature.to_string(),
            help: help.to_string(),
        });
        self
    }

    /// Register a custom type under its script name.
    pub fn ty<T: Variant + Clone>(&mut self, name: &str) -> &mut Self {
        self.engine.register_type_with_name::<T>(name);
        self
    }

    /// Make a type saveable by `save`/`load` under `tag` (its JSON carries the tag
    /// and a format version).
    pub fn saveable<T: Variant + Clone + Serialize + DeserializeOwned>(
        &mut self,
        tag: &str,
    ) -> &mut Self {
        let to: ToJson = Box::new(|d: &Dynamic| {
            d.read_lock::<T>()
                .and_then(|v| serde_json::to_value(&*v).ok())
        });
        let from: FromJson = Box::new(|v: serde_json::Value| {
            serde_json::from_value::<T>(v)
                .map(Dynamic::from)
                .map_err(|e| e.to_string())
        });
        self.saveables.kinds.insert(tag.to_string(), (to, from));
        self
    }
}
